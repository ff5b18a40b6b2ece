"""Where the stair task's episodes play: the staircase, its goals, the start.

`Arena` is built once per env from its config and the staircase
`scene.load` built, and holds arrays only; its methods are pure JAX of the
episode's riser height and goal. It answers what the rest of the env asks of
the scene:

- the episode's staircase (`flight`: a `stair_mix.Draw`, its riser from
  the curriculum, drawn from the env's mix or the env's own staircase) and
  the stair boxes' centres and surface height for it (the riser, and a
  mix's tread and width, move the boxes, mocap bodies, per episode);
- the curriculum's goals, each `dist` m along the line from the start to
  the scene's full goal, and one navigation field per goal (direction and
  path distance to it), which a mix's shorter treads carry with the start
  (`origin`: the straight corridor's field, translated);
- where an episode starts (home posture at the task's start, with position
  and yaw noise) and the mocap positions of boxes and goal marker;
- the plan bounds outside which an episode ends.

dm_control's locomotion arenas (mazes with spawn and target positions) hold
the same things apart from the task; `trip.Course` is a trip's own plan.
"""

import math

import jax
import jax.numpy as jp
import ml_collections
import numpy as np

from quadchair import curriculum
from quadchair import navigation
from quadchair import scene
from quadchair import stair_mix
from quadchair import stairs
from quadchair import touch


class Arena:
  """The staircase, goals and start of a task; see the module docstring."""

  def __init__(self, c: ml_collections.ConfigDict, built: stairs.StairScene,
               ids: scene.Ids, nmocap: int, home_qpos: np.ndarray,
               stand_height: float):
    """`home_qpos`: the robot's home posture (nq,); `stand_height`: its
    trunk origin above the walking surface (m)."""
    self._config = c
    self.built = built
    self._ids = ids
    self._nmocap = nmocap
    self._home_qpos = home_qpos
    self._stand_height = stand_height

    # Navigation fields, one per curriculum goal distance: a goal `dist` m
    # along the line from the start to the scene's full goal (7 m away on
    # the paper's stair).
    start, full = built.start(c.task), built.goals[c.task]
    full_distance = math.hypot(full.center[0] - start.x,
                               full.center[1] - start.y)
    fracs = [
        min(dist / full_distance, 1.0)
        for dist in curriculum.goal_distances(c.curriculum)
    ]
    goals = [built.goal(c.task, f) for f in fracs]
    hmap = navigation.rasterize(built, c.nav.resolution)
    field = navigation.build_field(
        hmap, goals, robot_radius=c.nav.robot_radius
    )
    navigation.check_reachable(field, built, c.task, len(goals) - 1)
    self.field = navigation.FieldArrays.from_field(field)
    self.goal_centers = np.array([g.center for g in goals])  # (G, 2) m
    self.goal_halves = np.array([g.half_size for g in goals])  # (G, 2) m

    # The boxes touch checks and the stair surface read.
    self.solid = touch.box_set(built.solid_boxes)
    self.walls = touch.box_set(built.wall_boxes)
    self.wall_centers = touch.wall_centers(built)
    self._solid_levels = np.array(
        [b.level for b in built.solid_boxes], float
    )
    self._solid_top_offset = np.array(
        [b.top_offset for b in built.solid_boxes]
    )
    x0, x1, y0, y1 = built.bounds
    # (xmin, xmax, ymin, ymax) m: the walkable plan with a 1 m margin.
    self.bounds = np.array([x0 - 1.0, x1 + 1.0, y0 - 1.0, y1 + 1.0])
    # The staircases episodes draw from (None: the env's own alone), and
    # how far the task's start moves per m of tread.
    self.mix = (stair_mix.entries(c.mix, built.spec, c.curriculum.kick_max)
                if stair_mix.active(c.mix) else None)
    self._start_shift = built.start_tread_shift.get(c.task, 0.0)

  def flight(self, riser, rng, kind=None) -> stair_mix.Draw:
    """An episode's staircase at the curriculum's `riser` (m): the mix's
    entry `kind` (drawn if None), or the env's own staircase at that
    riser."""
    if self.mix is None:
      return self.fixed(riser)
    return stair_mix.draw(self.mix, riser, rng, kind)

  def fixed(self, riser) -> stair_mix.Draw:
    """The env's own staircase at `riser` (m)."""
    spec = self.built.spec
    return stair_mix.Draw(jp.zeros((), jp.int32),
                          jp.asarray(riser, jp.float32),
                          jp.float32(spec.tread), jp.float32(spec.width))

  @staticmethod
  def flight_of(info) -> stair_mix.Draw:
    """The staircase of the episode `info` describes."""
    return stair_mix.Draw(info["stairs"], info["riser"], info["tread"],
                          info["width"])

  def episode_info(self, flight: stair_mix.Draw, goal_index) -> dict:
    """The info entries that describe an episode's staircase and goal
    (`flight_of` reads the staircase back)."""
    return {
        "riser": jp.asarray(flight.riser, jp.float32),
        # Its tread and width (m), its entry in the mix (0 without one),
        # and where its start, goals and fields lie against the env's own
        # staircase (m, plan).
        "tread": jp.asarray(flight.tread, jp.float32),
        "width": jp.asarray(flight.width, jp.float32),
        "stairs": jp.asarray(flight.kind, jp.int32),
        "origin": self.origin(flight),
        "goal_index": jp.asarray(goal_index, jp.int32),
        "goal_center": self.goal_at(goal_index, flight),
        "goal_half": self.goal_half_at(goal_index, flight),
    }

  def origin(self, flight: stair_mix.Draw):
    """(2,) m: where the episode's start, goals and fields lie against the
    env's own staircase (its descent starts on a landing that shorter
    treads bring nearer)."""
    if self.mix is None:
      return jp.zeros(2)
    shift = self._start_shift * (flight.tread - self.built.spec.tread)
    return jp.stack([shift, jp.zeros(())])

  def goal_half_at(self, goal_index, flight: stair_mix.Draw):
    """(2,) m: the half sizes of goal `goal_index` on the staircase."""
    del flight
    return jp.asarray(self.goal_halves, jp.float32)[goal_index]

  def goal_at(self, goal_index, flight: stair_mix.Draw):
    """(2,) m: the plan centre of goal `goal_index` on the episode's
    staircase."""
    center = jp.asarray(self.goal_centers, jp.float32)[goal_index]
    return center if self.mix is None else center + self.origin(flight)

  def _on_own(self, info, xy):
    """Plan point `xy` of the episode moved onto the env's own staircase,
    where the fields lie (untouched without a mix, so its arithmetic is
    the single staircase's)."""
    return xy if self.mix is None else xy - info["origin"]

  def box_centers(self, flight: stair_mix.Draw):
    """(nbox, 3) stair box centres (m) for the episode's staircase."""
    if self.mix is None:
      return scene.box_centers(self.built, flight.riser)
    return scene.box_centers(self.built, flight.riser, flight.tread,
                             flight.width)

  def walls_at(self, flight: stair_mix.Draw):
    """(nwall, 3) wall centres (m) for the episode's staircase."""
    if self.mix is None:
      return jp.asarray(self.wall_centers)
    return scene.wall_centers(self.built, flight.tread, flight.width)

  def solid_at(self, flight: stair_mix.Draw) -> touch.BoxSet:
    """The solid boxes' half sizes and yaws on the episode's staircase."""
    del flight  # one layout: the model's
    return self.solid

  def walls_set_at(self, flight: stair_mix.Draw) -> touch.BoxSet:
    """The walls' half sizes and yaws on the episode's staircase."""
    del flight
    return self.walls

  def bounds_at(self, flight: stair_mix.Draw):
    """(xmin, xmax, ymin, ymax) m outside which the episode ends."""
    del flight
    return self.bounds

  def _levels(self, flight: stair_mix.Draw):
    """(levels, top offsets) of the solid boxes (scene.box_tops)."""
    del flight
    return self._solid_levels, self._solid_top_offset

  def surface_height(self, flight: stair_mix.Draw, xy):
    """Height (m) of the stair surface under plan point `xy`."""
    centers = self.box_centers(flight)
    boxes = self.solid_at(flight)
    d = xy[None, :] - centers[:, :2]
    lx = boxes.cos * d[:, 0] + boxes.sin * d[:, 1]
    ly = -boxes.sin * d[:, 0] + boxes.cos * d[:, 1]
    inside = (jp.abs(lx) <= boxes.half[:, 0]) & (
        jp.abs(ly) <= boxes.half[:, 1]
    )
    top = scene.box_tops(*self._levels(flight), flight.riser)
    return jp.max(jp.where(inside, top, 0.0), initial=0.0)

  def goal_center(self, goal_index: int) -> np.ndarray:
    """Plan centre (m) of the curriculum goal `goal_index`."""
    return self.goal_centers[goal_index].copy()

  def _field(self, info):
    """(field index, its grid origin (2,) m) of the episode's goal."""
    return info["goal_index"], self.field.origin

  def nav_direction(self, info, xy):
    """Unit plan direction (world) toward the episode's goal at `xy`."""
    f = self.field
    index, origin = self._field(info)
    return navigation.lookup(f.direction, origin, f.resolution, index,
                             self._on_own(info, xy))

  def goal_distance(self, info, xy):
    """Path distance (m) from `xy` to the episode's goal."""
    f = self.field
    index, origin = self._field(info)
    return navigation.lookup_distance(f.distance, origin, f.resolution, index,
                                      self._on_own(info, xy))

  def _start(self, flight: stair_mix.Draw):
    """(x, y, yaw) (m, rad) of the task's nominal start."""
    del flight
    start = self.built.start(self._config.task)
    return jp.array([start.x, start.y]), start.yaw

  def start_qpos(self, rng, flight: stair_mix.Draw):
    """Home posture at the task's start, with position and yaw noise."""
    c = self._config
    start_xy, start_yaw = self._start(flight)
    k_xy, k_yaw = jax.random.split(rng)
    xy = start_xy + jax.random.uniform(
        k_xy, (2,), minval=-c.start.xy_noise, maxval=c.start.xy_noise
    )
    yaw = start_yaw + math.radians(c.start.yaw_noise_deg) * jax.random.uniform(
        k_yaw, (), minval=-1.0, maxval=1.0
    )
    if self.mix is not None:
      xy = xy + self.origin(flight)
    z = self.surface_height(flight, xy) + self._stand_height
    qpos = jp.asarray(self._home_qpos)
    quat = jp.array([jp.cos(yaw / 2), 0.0, 0.0, jp.sin(yaw / 2)])
    return qpos.at[0:2].set(xy).at[2].set(z).at[3:7].set(quat)

  def mocap_pos(self, flight: stair_mix.Draw, goal_index):
    """(nmocap, 3) positions (m): the stair boxes (and walls, where they
    slide), the goal marker."""
    centers = self.box_centers(flight)
    goal_xy = self.goal_at(goal_index, flight)
    goal_z = self.surface_height(flight, goal_xy) + 0.005
    mocap = jp.zeros((self._nmocap, 3))
    mocap = mocap.at[jp.asarray(self._ids.box_mocap)].set(centers)
    if len(self._ids.wall_mocap):
      mocap = mocap.at[jp.asarray(self._ids.wall_mocap)].set(
          self.walls_at(flight))
    return mocap.at[self._ids.goal_mocap].set(
        jp.concatenate([goal_xy, goal_z[None]])
    )
