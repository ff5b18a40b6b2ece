"""Turning staircases in a mix: one set of box slots, laid out per episode.

A mix of straight flights slides the env's own boxes (quadchair.stair_mix).
An L-shaped or spiral staircase has other boxes: other places, yaws and
sizes, and more or fewer of them. Placing each apart in one world would
cost MJX a collision pair per robot collider and box of every staircase
held; instead the env's model holds one set of box slots (the most solid
boxes and walls of any staircase in the mix, `Slots`), and each episode lays
its staircase's boxes into them: mocap positions and orientations, and the
boxes' half sizes per env (`physics`' shaped geoms). Slots a staircase
does not use are parked under the floor far off every plan (`park`).

`Shapes` holds, per layout (0: the env's own staircase, which straight
entries slide; then one per distinct turning geometry), the slots' boxes
as arrays and the layout's start, full goal and plan bounds; the arena
selects a layout's rows by the episode's entry (`stair_mix.Entries.shape`).
"""

import dataclasses
import math

import numpy as np

from quadchair import stairs

PARK_XY = (0.0, -100.0)  # m: far off any staircase's plan
PARK_HALF = (0.01, 0.01, 0.01)  # m


@dataclasses.dataclass(frozen=True)
class Slots:
  """How many solid boxes and walls the env's model holds."""

  solid: int
  wall: int


def slots_for(scenes) -> Slots:
  """The slots that hold any of the built `scenes`."""
  return Slots(max(len(s.solid_boxes) for s in scenes),
               max(len(s.wall_boxes) for s in scenes))


def park(built: stairs.StairScene, slots: Slots) -> stairs.StairScene:
  """`built` with parked boxes appended to fill `slots`: solid ones sunk
  under the floor and walls, both far off the plan (their order is the
  slots', solid boxes then walls, as `StairScene.boxes` keeps them)."""
  solid, walls = list(built.solid_boxes), list(built.wall_boxes)
  if len(solid) > slots.solid or len(walls) > slots.wall:
    raise ValueError(f"{built.spec.kind} staircase does not fit {slots}")
  for i in range(len(solid), slots.solid):
    solid.append(stairs.Box(f"slot_box_{i:02d}", PARK_XY, PARK_HALF, 0.0,
                            "step", 0))
  for j in range(len(walls), slots.wall):
    walls.append(stairs.Box(f"slot_wall_{j:02d}", PARK_XY, PARK_HALF, 0.0,
                            "wall", 0))
  return dataclasses.replace(built, boxes=tuple(solid + walls))


def _quats(boxes) -> np.ndarray:
  yaw = np.array([b.yaw for b in boxes], float)
  return np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)


@dataclasses.dataclass(frozen=True)
class Shapes:
  """Per layout k (axis 0) the slots' boxes and the layout's plan (m, rad).

  Solid slots: `box_*` [K, S, ...]; walls: `wall_*` [K, W, ...]; a box's
  centre is its plan centre and, for solid boxes, its top at `level`
  risers plus `top_offset` (scene.box_tops); walls stand at their layout's
  own height. `start` [K, 3] is the task's (x, y, yaw); `goal_center`,
  `goal_half` [K, 2] its full goal; `bounds` [K, 4] (xmin, xmax, ymin,
  ymax) the walkable plan with a 1 m margin.
  """

  box_xy: np.ndarray
  box_half: np.ndarray
  box_cos: np.ndarray
  box_sin: np.ndarray
  box_quat: np.ndarray
  box_level: np.ndarray
  box_top_offset: np.ndarray
  tread_shift: np.ndarray  # [K, S] m per m; nonzero on layout 0 only
  width_shift: np.ndarray
  wall_xy: np.ndarray
  wall_half: np.ndarray
  wall_cos: np.ndarray
  wall_sin: np.ndarray
  wall_quat: np.ndarray
  wall_z: np.ndarray
  wall_tread_shift: np.ndarray
  wall_width_shift: np.ndarray
  start: np.ndarray
  goal_center: np.ndarray
  goal_half: np.ndarray
  bounds: np.ndarray

  @property
  def count(self) -> int:
    return self.box_xy.shape[0]

  @classmethod
  def of(cls, scenes, task: str) -> "Shapes":
    """The tables of parked (`park`) built `scenes`, layout 0 first."""
    def field(boxes, f):
      return np.array([[f(b) for b in bs] for bs in boxes], float)

    solid = [s.solid_boxes for s in scenes]
    walls = [s.wall_boxes for s in scenes]
    if len({len(b) for b in solid}) > 1 or len({len(w) for w in walls}) > 1:
      raise ValueError("park every layout into the same slots first")
    start = [s.start(task) for s in scenes]
    goal = [s.goal(task) for s in scenes]
    return cls(
        box_xy=field(solid, lambda b: b.center_xy).reshape(len(scenes), -1, 2),
        box_half=field(solid, lambda b: b.half_size).reshape(
            len(scenes), -1, 3),
        box_cos=field(solid, lambda b: math.cos(b.yaw)),
        box_sin=field(solid, lambda b: math.sin(b.yaw)),
        box_quat=np.stack([_quats(b) for b in solid]),
        box_level=field(solid, lambda b: b.level),
        box_top_offset=field(solid, lambda b: b.top_offset),
        tread_shift=field(solid, lambda b: b.tread_shift),
        width_shift=field(solid, lambda b: b.width_shift),
        wall_xy=field(walls, lambda b: b.center_xy).reshape(
            len(scenes), -1, 2),
        wall_half=field(walls, lambda b: b.half_size).reshape(
            len(scenes), -1, 3),
        wall_cos=field(walls, lambda b: math.cos(b.yaw)),
        wall_sin=field(walls, lambda b: math.sin(b.yaw)),
        wall_quat=np.stack([_quats(w) for w in walls]),
        wall_z=np.array([[b.center(s.spec.riser)[2] for b in s.wall_boxes]
                         for s in scenes], float),
        wall_tread_shift=field(walls, lambda b: b.tread_shift),
        wall_width_shift=field(walls, lambda b: b.width_shift),
        start=np.array([[p.x, p.y, p.yaw] for p in start], float),
        goal_center=np.array([g.center for g in goal], float),
        goal_half=np.array([g.half_size for g in goal], float),
        bounds=np.array([[s.bounds[0] - 1.0, s.bounds[1] + 1.0,
                          s.bounds[2] - 1.0, s.bounds[3] + 1.0]
                         for s in scenes], float),
    )
