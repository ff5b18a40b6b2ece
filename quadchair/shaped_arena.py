"""The arena of a mix with turning staircases: layouts laid into box slots.

`ShapedArena` answers what `arena.Arena` answers, for an episode on any
layout of the mix (quadchair.stair_shapes): layout 0 is the env's own
staircase, which straight entries slide as before; layout k > 0 a turning
staircase at its own plan place, with its own start, full goal (every
curriculum level walks all of it: the level scales its riser) and
navigation field. Everything is selected from per-layout tables by the
episode's entry, inside the jitted step.

It adds what the physics needs to lay a layout out: the mocap orientations
(`mocap_quat`) and the slots' half sizes (`geom_size`, in `Ids.box_geoms`
then `Ids.wall_geoms` order).
"""

import jax.numpy as jp
import numpy as np

from quadchair import arena as arena_lib
from quadchair import navigation
from quadchair import scene
from quadchair import stair_mix
from quadchair import stair_shapes
from quadchair import stairs
from quadchair import touch


def for_env(c, spec: stairs.StairSpec, tallest: float):
  """(turning layouts, box slots) of env config `c`'s mix over its
  staircase `spec`; ((), None) where the model's boxes are its own."""
  if not stair_mix.active(c.mix):
    return (), None
  mix = stair_mix.entries(c.mix, spec, c.curriculum.kick_max)
  if not stair_mix.has_turning(mix):
    return (), None
  layouts = layout_scenes(mix, tallest)
  return layouts, stair_shapes.slots_for([stairs.build(spec), *layouts])


def arena(c, built: stairs.StairScene, layouts, ids: scene.Ids, nmocap: int,
          home_qpos: np.ndarray, stand_height: float) -> arena_lib.Arena:
  """The env's arena: a `ShapedArena` over turning `layouts`, else the
  plain one."""
  if layouts:
    return ShapedArena(c, built, layouts, ids, nmocap, home_qpos,
                       stand_height)
  return arena_lib.Arena(c, built, ids, nmocap, home_qpos, stand_height)


def layout_scenes(mix: stair_mix.Entries, tallest: float):
  """The built turning staircases of `mix`, their boxes deep enough for
  risers up to `tallest` (m)."""
  return tuple(
      stairs.build(spec.replace(riser=tallest,
                                max_riser=max(spec.max_riser, tallest)))
      for spec in mix.layouts)


class ShapedArena(arena_lib.Arena):
  """An `Arena` over the layouts of a mix; see the module docstring.

  `built` is the env's staircase parked into the slots that hold every
  layout (`stair_shapes.park`), as the model was loaded; `layouts` the
  built turning staircases (`layout_scenes`).
  """

  def __init__(self, c, built: stairs.StairScene, layouts, ids: scene.Ids,
               nmocap: int, home_qpos: np.ndarray, stand_height: float):
    super().__init__(c, built, ids, nmocap, home_qpos, stand_height)
    slots = stair_shapes.Slots(len(built.solid_boxes), len(built.wall_boxes))
    parked = [stair_shapes.park(b, slots) for b in layouts]
    self.shapes = stair_shapes.Shapes.of([built, *parked], c.task)
    self._shape_of = np.asarray(self.mix.shape, np.int32)
    self._base_goals = len(self.goal_centers)
    self.field, self._field_origins = _stacked_fields(
        self.field, [_full_goal_field(c, b) for b in layouts])

  def shape(self, flight: stair_mix.Draw):
    """The episode's layout index (0: the env's own staircase)."""
    return jp.asarray(self._shape_of)[flight.kind]

  def _pick(self, table, flight):
    return jp.asarray(table, jp.float32)[self.shape(flight)]

  def box_centers(self, flight: stair_mix.Draw):
    s = self.shapes
    xy = self._pick(s.box_xy, flight)
    xy = xy.at[:, 0].add(self._pick(s.tread_shift, flight)
                         * (flight.tread - self.built.spec.tread))
    xy = xy.at[:, 1].add(self._pick(s.width_shift, flight)
                         * (flight.width - self.built.spec.width))
    z = (scene.box_tops(*self._levels(flight), flight.riser)
         - self._pick(s.box_half, flight)[:, 2])
    return jp.concatenate([xy, z[:, None]], axis=1)

  def walls_at(self, flight: stair_mix.Draw):
    s = self.shapes
    xy = self._pick(s.wall_xy, flight)
    xy = xy.at[:, 0].add(self._pick(s.wall_tread_shift, flight)
                         * (flight.tread - self.built.spec.tread))
    xy = xy.at[:, 1].add(self._pick(s.wall_width_shift, flight)
                         * (flight.width - self.built.spec.width))
    return jp.concatenate([xy, self._pick(s.wall_z, flight)[:, None]], axis=1)

  def solid_at(self, flight: stair_mix.Draw) -> touch.BoxSet:
    s = self.shapes
    return touch.BoxSet(self._pick(s.box_half, flight),
                        self._pick(s.box_cos, flight),
                        self._pick(s.box_sin, flight))

  def walls_set_at(self, flight: stair_mix.Draw) -> touch.BoxSet:
    s = self.shapes
    return touch.BoxSet(self._pick(s.wall_half, flight),
                        self._pick(s.wall_cos, flight),
                        self._pick(s.wall_sin, flight))

  def bounds_at(self, flight: stair_mix.Draw):
    return self._pick(self.shapes.bounds, flight)

  def _levels(self, flight: stair_mix.Draw):
    return (self._pick(self.shapes.box_level, flight),
            self._pick(self.shapes.box_top_offset, flight))

  def _turning(self, flight):
    return self.shape(flight) > 0

  def goal_at(self, goal_index, flight: stair_mix.Draw):
    own = super().goal_at(goal_index, flight)
    return jp.where(self._turning(flight),
                    self._pick(self.shapes.goal_center, flight), own)

  def goal_half_at(self, goal_index, flight: stair_mix.Draw):
    own = super().goal_half_at(goal_index, flight)
    return jp.where(self._turning(flight),
                    self._pick(self.shapes.goal_half, flight), own)

  def _start(self, flight: stair_mix.Draw):
    start = self._pick(self.shapes.start, flight)
    return start[:2], start[2]

  def _field(self, info):
    shape = jp.asarray(self._shape_of)[info["stairs"]]
    index = jp.where(shape > 0, self._base_goals + shape - 1,
                     info["goal_index"])
    return index, jp.asarray(self._field_origins)[index]

  def mocap_quat(self, flight: stair_mix.Draw):
    """(nmocap, 4) orientations: the slots' boxes and walls, the rest
    (the goal marker) upright."""
    ids = self._ids
    quat = jp.zeros((self._nmocap, 4)).at[:, 0].set(1.0)
    quat = quat.at[jp.asarray(ids.box_mocap)].set(
        self._pick(self.shapes.box_quat, flight))
    return quat.at[jp.asarray(ids.wall_mocap)].set(
        self._pick(self.shapes.wall_quat, flight))

  def geom_size(self, kind):
    """(slots, 3) half sizes (m) of the solid slots, then the walls', for
    mix entry `kind` (a stair_mix.Draw's)."""
    k = jp.asarray(self._shape_of)[kind]
    return jp.concatenate([jp.asarray(self.shapes.box_half, jp.float32)[k],
                           jp.asarray(self.shapes.wall_half, jp.float32)[k]])


def _full_goal_field(c, built: stairs.StairScene) -> navigation.FieldArrays:
  """The navigation field of a turning staircase to its task's full goal."""
  hmap = navigation.rasterize(built, c.nav.resolution)
  field = navigation.build_field(hmap, [built.goal(c.task)],
                                 robot_radius=c.nav.robot_radius)
  navigation.check_reachable(field, built, c.task, 0)
  return navigation.FieldArrays.from_field(field)


def _stacked_fields(base: navigation.FieldArrays, extra):
  """One FieldArrays of `base`'s goals then `extra`'s (each on its own
  grid, edge-padded to the largest), and each goal's grid origin (F, 2)."""
  fields = [base, *extra]
  h = max(f.direction.shape[1] for f in fields)
  w = max(f.direction.shape[2] for f in fields)

  def pad(a):
    a = np.asarray(a)
    widths = [(0, 0), (0, h - a.shape[1]), (0, w - a.shape[2])]
    return np.pad(a, widths + [(0, 0)] * (a.ndim - 3), mode="edge")

  origins = np.concatenate([
      np.repeat(np.asarray(f.origin)[None], f.direction.shape[0], axis=0)
      for f in fields])
  stacked = navigation.FieldArrays(
      direction=jp.asarray(np.concatenate([pad(f.direction) for f in fields])),
      distance=jp.asarray(np.concatenate([pad(f.distance) for f in fields])),
      origin=jp.asarray(base.origin),
      resolution=base.resolution,
  )
  return stacked, origins.astype(np.float32)
