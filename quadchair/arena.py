"""Where the stair task's episodes play: the staircase, its goals, the start.

`Arena` is built once per env from its config and the staircase
`scene.load` built, and holds arrays only; its methods are pure JAX of the
episode's riser height and goal. It answers what the rest of the env asks of
the scene:

- the stair boxes' centres and the surface height for a riser (the riser
  moves the boxes, mocap bodies, per episode);
- the curriculum's goals, each `dist` m along the line from the start to
  the scene's full goal, and one navigation field per goal (direction and
  path distance to it);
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

  def box_centers(self, riser):
    """(nbox, 3) stair box centres (m) for a riser height (m)."""
    return scene.box_centers(self.built, riser)

  def surface_height(self, riser, xy):
    """Height (m) of the stair surface under plan point `xy`."""
    centers = self.box_centers(riser)
    boxes = self.solid
    d = xy[None, :] - centers[:, :2]
    lx = boxes.cos * d[:, 0] + boxes.sin * d[:, 1]
    ly = -boxes.sin * d[:, 0] + boxes.cos * d[:, 1]
    inside = (jp.abs(lx) <= boxes.half[:, 0]) & (
        jp.abs(ly) <= boxes.half[:, 1]
    )
    top = scene.box_tops(self._solid_levels, self._solid_top_offset, riser)
    return jp.max(jp.where(inside, top, 0.0), initial=0.0)

  def goal_center(self, goal_index: int) -> np.ndarray:
    """Plan centre (m) of the curriculum goal `goal_index`."""
    return self.goal_centers[goal_index].copy()

  def nav_direction(self, goal_index, xy):
    """Unit plan direction (world) toward goal `goal_index` at `xy`."""
    f = self.field
    return navigation.lookup(
        f.direction, f.origin, f.resolution, goal_index, xy
    )

  def goal_distance(self, goal_index, xy):
    """Path distance (m) from `xy` to goal `goal_index`."""
    f = self.field
    return navigation.lookup_distance(
        f.distance, f.origin, f.resolution, goal_index, xy
    )

  def start_qpos(self, rng, riser):
    """Home posture at the task's start, with position and yaw noise."""
    c = self._config
    start = self.built.start(c.task)
    k_xy, k_yaw = jax.random.split(rng)
    xy = jp.array([start.x, start.y]) + jax.random.uniform(
        k_xy, (2,), minval=-c.start.xy_noise, maxval=c.start.xy_noise
    )
    yaw = start.yaw + math.radians(c.start.yaw_noise_deg) * jax.random.uniform(
        k_yaw, (), minval=-1.0, maxval=1.0
    )
    z = self.surface_height(riser, xy) + self._stand_height
    qpos = jp.asarray(self._home_qpos)
    quat = jp.array([jp.cos(yaw / 2), 0.0, 0.0, jp.sin(yaw / 2)])
    return qpos.at[0:2].set(xy).at[2].set(z).at[3:7].set(quat)

  def mocap_pos(self, riser, goal_index):
    """(nmocap, 3) positions (m): the stair boxes, the goal marker."""
    centers = self.box_centers(riser)
    goal_xy = jp.asarray(self.goal_centers)[goal_index]
    goal_z = self.surface_height(riser, goal_xy) + 0.005
    mocap = jp.zeros((self._nmocap, 3))
    mocap = mocap.at[jp.asarray(self._ids.box_mocap)].set(centers)
    return mocap.at[self._ids.goal_mocap].set(
        jp.concatenate([goal_xy, goal_z[None]])
    )
