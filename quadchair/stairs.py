"""Staircases built from parameters: geometry, start poses, goals and MJCF.

World frame: z up, floor at z = 0. Every walkable or blocking solid is an
oriented box (`Box`); its top sits at `level * riser`, so one box list serves
any riser height: the MJX env moves the boxes (mocap bodies) per environment
when the curriculum changes the riser, and the navigation field rasterises the
same boxes. Walls are boxes of role "wall": seen by LiDAR and by the
geometric collision check, not by the contact solver.

A straight staircase (the paper's, by default) rises along +x with its first
riser at x = 0: tread k (k = 1 .. n-1) spans x in [(k-1) t, k t] at height
k r, and the upper landing starts at x = (n-1) t at height n r.
"""

import dataclasses
import math
import numbers
import os
import pathlib
from typing import Literal

import numpy as np

from quadchair import constants
from quadchair import validation

Kind = Literal["straight", "l_shaped", "spiral", "flat"]
Role = Literal["step", "landing", "wall"]
Task = Literal["ascent", "descent"]

TOE_RADIUS = 0.048  # m
MIN_WIDTH = 0.8  # m: the robot is 0.76 m wide across its LiDARs.
STAND_HEIGHT = 0.488  # m from the walking surface to the trunk origin (home).
# A box whose top would sit less than MIN_STEP above the floor is sunk to
# SUNK_TOP instead (physics, touch checks, LiDAR and surface heights alike):
# a tread 0.1 mm above the floor (the curriculum's first kick) doubles every
# toe contact there and makes a standing toe chatter between the two
# (0 <-> 800 N at 5 Hz in C MuJoCo).
MIN_STEP = 0.002  # m
SUNK_TOP = -0.01  # m
LEVEL_STEP = 0.005  # m between the samples that find where a level ends


class StairError(ValueError):
  """A staircase that cannot be built; the message says what to change."""


@dataclasses.dataclass(frozen=True)
class Box:
  """An oriented box; its top is at `level * riser` (+ `top_offset`)."""

  name: str
  center_xy: tuple[float, float]
  half_size: tuple[float, float, float]  # m, in the box frame
  yaw: float  # rad, about z
  role: Role
  level: int  # risers below the top face
  top_offset: float = 0.0  # m above level * riser (walls)
  # Where a staircase mix slides the box per episode (quadchair.stair_mix):
  # its centre moves by tread_shift * (tread - spec.tread) along x and by
  # width_shift * (width - spec.width) along y (m per m).
  tread_shift: float = 0.0
  width_shift: float = 0.0

  def center(self, riser: float) -> tuple[float, float, float]:
    top = self.level * riser + self.top_offset
    return (*self.center_xy, top - self.half_size[2])


@dataclasses.dataclass(frozen=True)
class StairSpec:
  """Parameters of one staircase. Lengths in metres, angles in degrees."""

  kind: Kind = "straight"
  num_steps: int = 10  # risers
  riser: float = 0.12
  tread: float = 0.30
  width: float = 2.0  # clear width between the walls
  floor_length: float = 4.0  # floor before the first riser (straight, L)
  landing_length: float = 4.0  # upper landing (straight, L)
  wall_height: float = 1.0  # above the landing; 0 = no walls
  wall_thickness: float = 0.1
  max_riser: float = 0.25  # deepest riser the boxes must reach down for
  # L-shaped: risers of the first flight (the rest go after the turn).
  first_flight: int = 5
  # Spiral: plan angle per riser and radii of the walking annulus.
  spiral_step_angle: float = 24.0
  spiral_inner_radius: float = 0.4
  spiral_outer_radius: float = 2.0
  spiral_landing_angle: float = 60.0

  def __post_init__(self):
    self._check_numbers()
    if self.kind not in ("straight", "l_shaped", "spiral", "flat"):
      raise StairError(
          f"unknown staircase kind {self.kind!r}: use straight, l_shaped,"
          " spiral or flat"
      )
    if self.kind != "flat" and self.num_steps < 1:
      raise StairError(
          f"num_steps={self.num_steps}: a staircase needs at least 1 riser"
      )
    if self.riser < 0:
      raise StairError(f"riser={self.riser} m: a riser cannot be negative")
    if self.riser > self.max_riser:
      raise StairError(
          f"riser={self.riser} m exceeds max_riser={self.max_riser} m: raise"
          " max_riser"
      )
    if self.kind != "spiral" and self.tread < 2 * TOE_RADIUS:
      raise StairError(
          f"tread={self.tread} m is shorter than a toe ({2 * TOE_RADIUS} m):"
          " use a tread of at least that"
      )
    if self.kind != "spiral" and self.width < MIN_WIDTH:
      raise StairError(
          f"width={self.width} m is narrower than the robot: use at least"
          f" {MIN_WIDTH} m"
      )
    if self.kind == "l_shaped" and not 1 <= self.first_flight < self.num_steps:
      raise StairError(
          f"first_flight={self.first_flight} must lie in [1,"
          f" num_steps={self.num_steps})"
      )
    if self.kind == "spiral" and (
        self.spiral_outer_radius - self.spiral_inner_radius < MIN_WIDTH
    ):
      raise StairError(
          "spiral annulus narrower than the robot: widen"
          " spiral_outer_radius - spiral_inner_radius"
      )
    if self.kind == "spiral":
      total = (self.num_steps + 1) * self.spiral_step_angle
      if total + self.spiral_landing_angle > 330:
        raise StairError(
            "spiral turns too far: (num_steps + 1) * spiral_step_angle +"
            " spiral_landing_angle must stay under 330 degrees"
        )
    for name in ("floor_length", "landing_length"):
      if getattr(self, name) < 1.0:
        raise StairError(f"{name}={getattr(self, name)} m: use at least 1 m")

  def _check_numbers(self):
    """Whole numbers for counts, finite numbers for lengths and angles."""
    for f in dataclasses.fields(self):
      value = getattr(self, f.name)
      if f.type is int and (
          not isinstance(value, numbers.Integral) or isinstance(value, bool)
      ):
        raise StairError(f"{f.name}={value!r}: must be a whole number")
      if f.type is float and not (
          validation.is_number(value) and math.isfinite(value)
      ):
        raise StairError(f"{f.name}={value!r}: must be a finite number")

  def replace(self, **kw) -> "StairSpec":
    return dataclasses.replace(self, **kw)


# Named scenes: the paper's public stair is the default ("straight" names
# it too). The rest are the staircases the paper left open (its section 7:
# "not complex stairs such as spiral stairs") and the steep and narrow
# flights that commercial stair-climbers are rated for (issue 30).
SCENES: dict[str, StairSpec] = {
    "stairs": StairSpec(),
    "flat": StairSpec(kind="flat"),
    "l_shaped": StairSpec(kind="l_shaped", num_steps=10, first_flight=5),
    "domestic": StairSpec(
        riser=0.23, tread=0.15, width=1.2, num_steps=12, floor_length=5.0
    ),
    "spiral": StairSpec(kind="spiral", num_steps=10, riser=0.16),
    "spiral_12": StairSpec(kind="spiral", num_steps=10, riser=0.12),
    "steep_18": StairSpec(riser=0.18, tread=0.28),
    "steep_20": StairSpec(riser=0.20, tread=0.25),
    "narrow": StairSpec(width=1.2),
}
ALIASES = {"straight": "stairs"}
# The staircases every policy is judged on, both ways (the evaluator's
# experiments/stairs/grid.json and the model cards).
EVALUATION_SET = ("straight", "l_shaped", "spiral_12", "spiral", "steep_18",
                  "steep_20", "narrow")


def scene_spec(name: str) -> StairSpec:
  """Returns the named scene's spec; unknown names list the known ones."""
  try:
    return SCENES[ALIASES.get(name, name)]
  except KeyError:
    known = sorted([*SCENES, *ALIASES])
    raise StairError(
        f"unknown scene {name!r}: choose one of {', '.join(known)}"
    ) from None


def walking_tread(spec: StairSpec) -> float:
  """Tread depth (m) along the walking line: a straight flight's tread, a
  spiral's arc at the middle of its annulus."""
  if spec.kind == "spiral":
    mid = (spec.spiral_inner_radius + spec.spiral_outer_radius) / 2
    return mid * math.radians(spec.spiral_step_angle)
  return spec.tread


def pitch_deg(spec: StairSpec, riser: float | None = None) -> float:
  """The flight's pitch (deg) along its walking line; 0 on flat ground."""
  if spec.kind == "flat":
    return 0.0
  rise = spec.riser if riser is None else riser
  return math.degrees(math.atan2(rise, walking_tread(spec)))


@dataclasses.dataclass(frozen=True)
class Pose2D:
  x: float
  y: float
  yaw: float  # rad


@dataclasses.dataclass(frozen=True)
class GoalBox:
  """Axis-aligned goal region in the plane (the paper's 1 m x 1 m square)."""

  center: tuple[float, float]
  half_size: tuple[float, float] = (0.5, 0.5)


@dataclasses.dataclass(frozen=True)
class StairScene:
  """A built staircase: boxes, start poses and goals for both tasks."""

  spec: StairSpec
  boxes: tuple[Box, ...]
  starts: dict[str, Pose2D]
  goals: dict[str, GoalBox]
  # Plan-view bounds of everything walkable: (xmin, xmax, ymin, ymax).
  bounds: tuple[float, float, float, float]
  # A task's start (and so its goals) moves along x by this many times the
  # change of tread when a staircase mix slides the boxes (m per m).
  start_tread_shift: dict[str, float] = dataclasses.field(
      default_factory=dict)

  @property
  def solid_boxes(self) -> tuple[Box, ...]:
    return tuple(b for b in self.boxes if b.role != "wall")

  @property
  def wall_boxes(self) -> tuple[Box, ...]:
    return tuple(b for b in self.boxes if b.role == "wall")

  def start(self, task: Task) -> Pose2D:
    return self.starts[task]

  def goal(self, task: Task, distance_fraction: float = 1.0) -> GoalBox:
    """Goal `distance_fraction` of the way from the start to the full goal.

    This is the paper's goal-distance curriculum (0.1 m to 7 m): the goal
    slides along the straight line from the start. It is only meaningful on
    straight staircases; other kinds use their full goal.
    """
    full = self.goals[task]
    if self.spec.kind not in ("straight", "flat") or distance_fraction >= 1:
      return full
    s = self.starts[task]
    f = max(distance_fraction, 0.0)
    cx = s.x + f * (full.center[0] - s.x)
    cy = s.y + f * (full.center[1] - s.y)
    return GoalBox((cx, cy), full.half_size)

  def surface_height(self, x, y, riser: float | None = None):
    """Height (m) of the highest solid top over plan points x, y (numpy)."""
    riser = self.spec.riser if riser is None else riser
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    h = np.zeros(x.shape)
    for b in self.solid_boxes:
      inside = inside_footprint(b, x, y)
      top = b.level * riser + b.top_offset
      top = SUNK_TOP if top < MIN_STEP else top
      h = np.where(inside & (top > h), top, h)
    return h

  def start_height(self, task: Task, riser: float | None = None) -> float:
    s = self.starts[task]
    return float(self.surface_height(s.x, s.y, riser)) + STAND_HEIGHT


def inside_footprint(b: Box, x, y):
  """True where plan points (x, y) lie over box `b` (numpy, broadcasting)."""
  c, s = math.cos(b.yaw), math.sin(b.yaw)
  dx, dy = x - b.center_xy[0], y - b.center_xy[1]
  lx, ly = c * dx + s * dy, -s * dx + c * dy
  return (np.abs(lx) <= b.half_size[0]) & (np.abs(ly) <= b.half_size[1])


def build(spec: StairSpec) -> StairScene:
  """Builds the boxes, starts and goals of `spec` (deterministic)."""
  return {
      "straight": _straight,
      "flat": _straight,
      "l_shaped": _l_shaped,
      "spiral": _spiral,
  }[spec.kind](spec)


def _column(spec, level, depth=None):
  """Half height of a box whose top is at `level` risers.

  Boxes reach down to the floor at the deepest riser the spec allows, so no
  gap opens under a tread when the env lowers or raises the risers.
  """
  depth = level * spec.max_riser if depth is None else depth
  return max(depth, 0.05) / 2 + 0.05


def _straight(spec: StairSpec) -> StairScene:
  n, t, w = spec.num_steps, spec.tread, spec.width
  boxes = []
  if spec.kind == "flat":
    n = 0
  for k in range(1, n):
    boxes.append(
        Box(
            f"step_{k:02d}",
            ((k - 0.5) * t, 0.0),
            (t / 2, w / 2, _column(spec, k)),
            0.0,
            "step",
            k,
            tread_shift=k - 1,  # its nosing; the next step hides the rest
        )
    )
  x_land = (spec.num_steps - 1) * t
  if n:
    boxes.append(
        Box(
            "landing",
            (x_land + spec.landing_length / 2, 0.0),
            (spec.landing_length / 2, w / 2, _column(spec, n)),
            0.0,
            "landing",
            n,
            tread_shift=n - 1,
        )
    )
  x0, x1 = -spec.floor_length, x_land + spec.landing_length
  boxes += _corridor_walls(spec, x0, x1, 0.0, w, n)
  # Starts and goals of the reference (unity_reference.md, 5.6), shifted to
  # this frame: ascent starts 2 m before the first riser, goal 7 m ahead;
  # descent starts 1.8 m onto the landing, goal 7 m back on the floor.
  ascent_start = Pose2D(-2.0, 0.0, 0.0)
  descent_start = Pose2D(x_land + 1.8, 0.0, 0.0)
  starts = {"ascent": ascent_start, "descent": descent_start}
  goals = {
      "ascent": GoalBox((ascent_start.x + 7.0, 0.0)),
      "descent": GoalBox((descent_start.x - 7.0, 0.0)),
  }
  if x1 < goals["ascent"].center[0] + 0.5 or x0 > goals["descent"].center[0] - 0.5:
    raise StairError(
        "floor_length/landing_length too short for the 7 m goals: lengthen"
        " them"
    )
  return StairScene(spec, tuple(boxes), starts, goals, (x0, x1, -w / 2, w / 2),
                    {"ascent": 0.0, "descent": float(spec.num_steps - 1)})


def _corridor_walls(spec, x0, x1, yc, w, n):
  """Side and end walls of an axis-aligned corridor along x."""
  if spec.wall_height <= 0:
    return []
  th, hw = spec.wall_thickness, w / 2
  top = spec.wall_height
  hz = _column(spec, n) + top / 2
  length = x1 - x0
  walls = []
  for side, name in ((1, "wall_left"), (-1, "wall_right")):
    walls.append(
        Box(
            name,
            ((x0 + x1) / 2, yc + side * (hw + th / 2)),
            (length / 2 + th, th / 2, hz),
            0.0,
            "wall",
            n,
            top,
            width_shift=side / 2,
        )
    )
  for x, name, shift in ((x0 - th / 2, "wall_start", 0),
                         (x1 + th / 2, "wall_end", spec.num_steps - 1)):
    walls.append(
        Box(name, (x, yc), (th / 2, hw, hz), 0.0, "wall", n, top,
            tread_shift=shift)
    )
  return walls


def _l_shaped(spec: StairSpec) -> StairScene:
  """First flight along +x, a square mid-landing, then a left turn (+y)."""
  n1, n, t, w = spec.first_flight, spec.num_steps, spec.tread, spec.width
  n2 = n - n1
  boxes = []
  for k in range(1, n1):
    boxes.append(
        Box(f"step_{k:02d}", ((k - 0.5) * t, 0.0),
            (t / 2, w / 2, _column(spec, k)), 0.0, "step", k)
    )
  xl = (n1 - 1) * t  # mid-landing spans x in [xl, xl + w]
  boxes.append(
      Box("mid_landing", (xl + w / 2, 0.0), (w / 2, w / 2, _column(spec, n1)),
          0.0, "landing", n1)
  )
  xc = xl + w / 2  # second flight centre line (x)
  for j in range(1, n2):
    y = w / 2 + (j - 0.5) * t
    boxes.append(
        Box(f"step_{n1 + j:02d}", (xc, y), (w / 2, t / 2,
            _column(spec, n1 + j)), 0.0, "step", n1 + j)
    )
  y_land = w / 2 + (n2 - 1) * t
  boxes.append(
      Box("landing", (xc, y_land + spec.landing_length / 2),
          (w / 2, spec.landing_length / 2, _column(spec, n)), 0.0,
          "landing", n)
  )
  if spec.wall_height > 0:
    th, top = spec.wall_thickness, spec.wall_height
    hz = _column(spec, n) + top / 2
    x0, x_far = -spec.floor_length, xl + w
    y_end = y_land + spec.landing_length

    def wall(name, x_a, x_b, y_a, y_b):
      boxes.append(
          Box(name, ((x_a + x_b) / 2, (y_a + y_b) / 2),
              ((x_b - x_a) / 2, (y_b - y_a) / 2, hz), 0.0, "wall", n, top)
      )

    wall("wall_right", x0 - th, x_far + th, -w / 2 - th, -w / 2)
    wall("wall_far", x_far, x_far + th, -w / 2, y_end + th)
    wall("wall_left_1", x0 - th, xl, w / 2, w / 2 + th)
    wall("wall_left_2", xl - th, xl, w / 2, y_end + th)
    wall("wall_start", x0 - th, x0, -w / 2, w / 2)
    wall("wall_end", xl, x_far, y_end, y_end + th)
  start = Pose2D(-2.0, 0.0, 0.0)
  goal_y = y_land + min(2.0, spec.landing_length - 0.6)
  # Descent walks backwards (the reference's way): face up the flight.
  top_start = Pose2D(xc, goal_y, math.pi / 2)
  starts = {"ascent": start, "descent": top_start}
  goals = {
      "ascent": GoalBox((xc, goal_y)),
      "descent": GoalBox((-2.0, 0.0)),
  }
  bounds = (-spec.floor_length, xl + w, -w / 2, y_land + spec.landing_length)
  return StairScene(spec, tuple(boxes), starts, goals, bounds)


def _spiral(spec: StairSpec) -> StairScene:
  """Steps winding counter-clockwise around a central column at the origin."""
  n = spec.num_steps
  r0, r1 = spec.spiral_inner_radius, spec.spiral_outer_radius
  da = math.radians(spec.spiral_step_angle)
  rm, half_r = (r0 + r1) / 2, (r1 - r0) / 2
  half_t = r1 * math.tan(da / 2) + 0.02  # covers the outer arc, overlaps inside
  boxes = []
  for k in range(1, n + 1):
    a = (k - 0.5) * da
    boxes.append(
        Box(f"step_{k:02d}", (rm * math.cos(a), rm * math.sin(a)),
            (half_r, half_t, _column(spec, k)), a, "step", k)
    )
  # Landing: a sector of slabs at the top, beyond the last step.
  land_steps = max(1, round(spec.spiral_landing_angle / spec.spiral_step_angle))
  for j in range(land_steps):
    a = (n + j + 0.5) * da
    boxes.append(
        Box(f"landing_{j:02d}", (rm * math.cos(a), rm * math.sin(a)),
            (half_r, half_t, 0.06), a, "landing", n + 1)
    )
  if spec.wall_height > 0:
    th, top = spec.wall_thickness, spec.wall_height
    hz = _column(spec, n + 1) + top / 2
    segments = 24
    for i in range(segments):
      a = (i + 0.5) * 2 * math.pi / segments
      half_len = (r1 + th) * math.tan(math.pi / segments) + 0.01
      rc = r1 + th / 2
      boxes.append(
          Box(f"wall_outer_{i:02d}", (rc * math.cos(a), rc * math.sin(a)),
              (th / 2, half_len, hz), a, "wall", n + 1, top)
      )
    boxes.append(
        Box("column", (0.0, 0.0), (r0, r0, hz), 0.0, "wall", n + 1, top)
    )
  start_angle = -math.radians(spec.spiral_step_angle) * 1.2
  start = Pose2D(rm * math.cos(start_angle), rm * math.sin(start_angle),
                 start_angle + math.pi / 2)
  goal_angle = (n + land_steps / 2) * da
  goal = (rm * math.cos(goal_angle), rm * math.sin(goal_angle))
  top = Pose2D(*goal, goal_angle + math.pi / 2)  # faces up: walks backwards
  starts = {"ascent": start, "descent": top}
  goals = {"ascent": GoalBox(goal, (0.4, 0.4)),
           "descent": GoalBox((start.x, start.y), (0.4, 0.4))}
  bounds = (-r1, r1, -r1, r1)
  return StairScene(spec, tuple(boxes), starts, goals, bounds)


# ---------------------------------------------------------------------------
# Lanes onto and off the stairs (the trip's plan)
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Lane:
  """A straight lane between a staircase and its floor or landing (plan, m).

  The line through `pose` along its yaw, which points up the flight;
  `edge` is where it meets the stairs (the first riser, or the top edge of
  the last flight) and `end` where the level floor or landing beyond them
  ends (an end wall, the outer wall or the landing's far edge).
  """

  pose: Pose2D
  edge: tuple[float, float]
  end: tuple[float, float]


def lanes(scene: StairScene) -> dict[str, Lane]:
  """The bottom lane, through the ascent's start (on the floor), and the
  top lane, through the descent's start (on the landing).

  Straight and L-shaped lanes follow their flights (the formulas are the
  builders'); the spiral's are tangents to its walking circle, their edges
  and ends from its boxes and outer wall.
  """
  spec = scene.spec
  if spec.kind == "flat":
    raise StairError("a flat floor has no stairs: use kind straight")
  up, down = scene.starts["ascent"], scene.starts["descent"]
  if spec.kind == "spiral":
    return _spiral_lanes(scene, up, down)
  if spec.kind == "straight":
    x_land = (spec.num_steps - 1) * spec.tread
    top = ((x_land, 0.0), (x_land + spec.landing_length, 0.0))
  else:  # l_shaped: the second flight rises along +y at x = xc
    n2, w = spec.num_steps - spec.first_flight, spec.width
    xc = (spec.first_flight - 1) * spec.tread + w / 2
    y_land = w / 2 + (n2 - 1) * spec.tread
    top = ((xc, y_land), (xc, y_land + spec.landing_length))
  return {"bottom": Lane(up, (0.0, 0.0), (-spec.floor_length, 0.0)),
          "top": Lane(down, *top)}


def _spiral_lanes(scene: StairScene, up: Pose2D, down: Pose2D):
  """The spiral's lanes: tangents at its starts, meeting the first riser
  (step 1's near face) and the top edge (the landing's near face). Each
  lane's floor or landing ends where its level surface does (the bottom
  lane runs under the landing's slabs, which the surface heights and the
  navigation field count as landing) or at the outer wall."""
  boxes = {b.name: b for b in scene.boxes}
  first = min(n for n in boxes if n.startswith("landing_"))
  r1 = scene.spec.spiral_outer_radius
  out = {}
  for name, pose, box, sign in (("bottom", up, boxes["step_01"], -1),
                                ("top", down, boxes[first], 1)):
    edge = _face_hit(pose, box)
    wall = _along(pose, _circle_hit(pose, r1, sign))
    end = _level_end(scene, pose, _along(pose, edge), wall)
    out[name] = Lane(pose, edge, end)
  return out


def _level_end(scene: StairScene, pose: Pose2D, edge: float, wall: float):
  """The last plan point, LEVEL_STEP apart from `edge` (m along the line
  through `pose`) toward `wall` (m along it), whose surface is as high as
  the one just past the edge."""
  sign = math.copysign(1.0, wall - edge)
  t = edge + sign * LEVEL_STEP * np.arange(
      1, int(abs(wall - edge) / LEVEL_STEP) + 1)
  x = pose.x + t * math.cos(pose.yaw)
  y = pose.y + t * math.sin(pose.yaw)
  h = scene.surface_height(x, y)
  off = np.flatnonzero(np.abs(h - h[0]) > 1e-9)
  last = off[0] - 1 if len(off) else len(t) - 1
  return (float(x[last]), float(y[last]))


def _along(pose: Pose2D, p) -> float:
  """Distance (m) of plan point `p` along `pose`'s heading from it."""
  return ((p[0] - pose.x) * math.cos(pose.yaw)
          + (p[1] - pose.y) * math.sin(pose.yaw))


def _face_hit(pose: Pose2D, b: Box) -> tuple[float, float]:
  """Where the line through `pose` meets box `b`'s near face (local -y:
  the riser of a spiral's step or landing slab)."""
  c, s = math.cos(b.yaw), math.sin(b.yaw)
  qx = b.center_xy[0] + b.half_size[1] * s
  qy = b.center_xy[1] - b.half_size[1] * c
  ux, uy = math.cos(pose.yaw), math.sin(pose.yaw)
  t = ((qx - pose.x) * s - (qy - pose.y) * c) / (ux * s - uy * c)
  return (pose.x + t * ux, pose.y + t * uy)


def _circle_hit(pose: Pose2D, radius: float, sign: int):
  """Where the line through `pose` meets the circle of `radius` about the
  origin, ahead of it (sign +1) or behind it (-1)."""
  ux, uy = math.cos(pose.yaw), math.sin(pose.yaw)
  b = pose.x * ux + pose.y * uy
  t = -b + sign * math.sqrt(b * b - (pose.x**2 + pose.y**2) + radius**2)
  return (pose.x + t * ux, pose.y + t * uy)


# ---------------------------------------------------------------------------
# MJCF
# ---------------------------------------------------------------------------

_SCENE_TEMPLATE = """<mujoco model="quadchair {name}">
  <!-- Generated by quadchair.stairs from {spec!r}. -->
  <include file="{robot}"/>
  <statistic center="1.5 0 0.8" extent="5"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="-130" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0"
      width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge"
      rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8"
      width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true"
      texrepeat="5 5" reflectance="0.1"/>
    <material name="stair" rgba="0.72 0.70 0.66 1"/>
    <material name="wall" rgba="0.85 0.84 0.80 0.35"/>
  </asset>
  <default>
    <default class="stair">
      <geom type="box" contype="0" conaffinity="1" condim="3" group="0"
        friction="0.8 0.02 0.01" material="stair"/>
    </default>
    <default class="wall">
      <geom type="box" contype="0" conaffinity="0" group="0" material="wall"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1"
      condim="3" friction="0.8 0.02 0.01" group="0" material="groundplane"/>
{bodies}
    <body name="goal" mocap="true" pos="{goal_x} {goal_y} {goal_z}">
      <site name="goal" type="box" size="{goal_hx} {goal_hy} 0.005"
        rgba="0.9 0.1 0.1 0.4" group="2"/>
    </body>
  </worldbody>
  <keyframe>
    <key name="home" qpos="{qpos}" ctrl="{ctrl}" mpos="{mpos}" mquat="{mquat}"/>
  </keyframe>
</mujoco>
"""


def _fmt(*xs) -> str:
  return " ".join(f"{x:.6g}" for x in xs)


def to_mjcf(
    scene: StairScene,
    name: str = "stairs",
    task: Task = "ascent",
    robot_file: str = constants.ROBOT_XML.name,
    slide: bool = False,
) -> str:
  """MJCF of the scene with the robot standing at the `task` start (home).

  Steps and landings are mocap bodies (per-env riser changes move them);
  walls are static, non-colliding boxes, or mocap bodies too where `slide`
  (a staircase mix moves them per episode). The keyframe `home` holds the
  robot's home posture at the start pose and every mocap body's pose.
  """
  from quadchair import posture  # pylint: disable=import-outside-toplevel

  riser = scene.spec.riser
  lines, mpos, mquat = [], [], []
  for b in scene.boxes:
    cx, cy, cz = b.center(riser)
    q = (math.cos(b.yaw / 2), 0.0, 0.0, math.sin(b.yaw / 2))
    if b.role == "wall" and not slide:
      lines.append(
          f'    <geom name="{b.name}" class="wall" pos="{_fmt(cx, cy, cz)}"'
          f' quat="{_fmt(*q)}" size="{_fmt(*b.half_size)}"/>'
      )
      continue
    cls = "wall" if b.role == "wall" else "stair"
    lines.append(
        f'    <body name="{b.name}" mocap="true" pos="{_fmt(cx, cy, cz)}"'
        f' quat="{_fmt(*q)}">\n      <geom name="{b.name}" class="{cls}"'
        f' size="{_fmt(*b.half_size)}"/>\n    </body>'
    )
    mpos += [cx, cy, cz]
    mquat += list(q)
  goal = scene.goal(task)
  goal_z = float(scene.surface_height(*goal.center)) + 0.005
  mpos += [goal.center[0], goal.center[1], goal_z]
  mquat += [1.0, 0.0, 0.0, 0.0]
  start = scene.start(task)
  qpos = posture.home_qpos(
      (start.x, start.y, scene.start_height(task)), start.yaw,
      descent=task == "descent",
  )
  return _SCENE_TEMPLATE.format(
      name=name,
      spec=scene.spec,
      robot=robot_file,
      bodies="\n".join(lines),
      goal_x=f"{goal.center[0]:.6g}",
      goal_y=f"{goal.center[1]:.6g}",
      goal_z=f"{goal_z:.6g}",
      goal_hx=f"{goal.half_size[0]:.6g}",
      goal_hy=f"{goal.half_size[1]:.6g}",
      qpos=_fmt(*qpos),
      ctrl=_fmt(*posture.home_ctrl(descent=task == "descent")),
      mpos=_fmt(*mpos),
      mquat=_fmt(*mquat),
  )


def write_mjcf(out, scene_name: str, task: Task = "ascent") -> pathlib.Path:
  """Writes a named scene's MJCF to `out`, loadable from where it lands.

  The robot is included by its path relative to `out`'s folder (MuJoCo
  resolves includes against the including file). The write is atomic.
  """
  out = pathlib.Path(out)
  if not out.parent.is_dir():
    raise StairError(f"--out {out}: folder {out.parent} does not exist")
  robot = os.path.relpath(constants.ROBOT_XML, out.parent.absolute())
  xml = to_mjcf(build(scene_spec(scene_name)), scene_name, task, robot)
  tmp = out.with_name(out.name + ".tmp")
  try:
    tmp.write_text(xml, encoding="utf-8")
    os.replace(tmp, out)
  except OSError as e:
    tmp.unlink(missing_ok=True)
    raise StairError(f"--out {out}: cannot write ({e.strerror})") from None
  return out


def main(argv=None):
  """Writes a scene's MJCF: python -m quadchair.stairs --scene stairs --out F."""
  import argparse  # pylint: disable=import-outside-toplevel

  p = argparse.ArgumentParser(
      prog="python -m quadchair.stairs", description=main.__doc__,
      formatter_class=argparse.ArgumentDefaultsHelpFormatter,
      allow_abbrev=False,
  )
  p.add_argument("--scene", default="stairs", help=", ".join(sorted(SCENES)))
  p.add_argument("--task", default="ascent", choices=("ascent", "descent"),
                 help="where the robot starts (keyframe home)")
  p.add_argument("--out", required=True, help="MJCF file to write")
  args = p.parse_args(argv)
  try:
    write_mjcf(args.out, args.scene, args.task)
  except StairError as e:
    p.exit(2, f"error: {e}\n")
  print(f"wrote {args.out}")


if __name__ == "__main__":
  main()
