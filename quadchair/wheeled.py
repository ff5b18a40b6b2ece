"""Wheeled mode: knee-wheel posture, swerve drive, chair poses, mode changes.

The robot has a wheel at each knee (seed paper 3.1-3.2). In the wheeled
posture every thigh is vertical (hip ab/ad 0, hip pitch 0), so the wheel
centre sits `knee_depth` = 0.40 m straight below the hip-pitch axis and the
trunk rides `knee_depth + radius` = 0.50 m above the floor; each knee folds
the shank forward and up to 5 deg short of its -150 deg limit, which lifts
the toe sphere 0.38 m and the shank capsule 0.076 m clear of the floor, so
only the four wheel spheres touch it.

Steering is the thigh-yaw joint (upper2, axis z along the vertical thigh).
The wheel centre is `wheel_offset` (0.062 m) outboard of that axis, so a
wheel's contact point moves on a circle as it steers; `swerve` solves the
standard swerve-drive kinematics at the actual contact point, and the wheel
speed also carries the rolling that steering itself needs (the contact point
moves along the rolling direction at `wheel_offset` x steering rate). A
wheel never steers more than 90 deg from where it points: the equivalent
direction 180 deg away, with the wheel speed negated, is used instead.

Chair (paper figure 2): named poses `ride`, `forward_tilt` and `recline`,
reached with `chair_transition`, a quintic (minimum-jerk) `Ramp` whose
peak joint rates stay under CHAIR_RATE and whose planned seat pitch moves
monotonically between the two poses' values at most SEAT_PITCH_RATE.

Mode changes (`walk_to_wheel`, `wheel_to_walk`): all four toes stay planted
while the trunk slides backwards over them (the feet move forward in the
trunk frame) into the handover pose: the toes on the floor `toe_reach`
ahead of the wheels, the wheels HANDOVER_GAP above it, the thighs swung
back by `handover_thigh`, an angle that depends on the centre of mass (the
seat turned for descent puts it behind the trunk centre) so that the toes
alone and the wheels alone carry it with equal margins. Then the knees fold,
the toes lift and the braked wheels take the load, and the thighs swing to
vertical over them. The reverse runs the same poses backwards. The trunk is
always on four contacts and moves slowly (peak FOOT_SPEED over the toes,
WHEEL_SPEED over the wheels); a braked wheel keeps its orientation in the
world (`TransitionPlayer`), so it pivots instead of rolling as the thigh
swings. TRANSITION_MAX_TILT and TRANSITION_MAX_SEAT_PITCH are the bounds
tests/test_wheeled.py measures.
"""

import dataclasses
import functools
import math

import mujoco
import numpy as np

from quadchair import constants
from quadchair import kinematics
from quadchair import posture

KNEE_FOLD_MARGIN = math.radians(5.0)  # rad short of the knee's lower limit
HANDOVER_GAP = 0.01  # m, wheel above the floor while the toes carry
FOOT_SPEED = 0.15  # m/s, peak trunk speed over planted toes
WHEEL_SPEED = 0.08  # m/s, peak trunk speed over the braked wheels
KNEE_RATE = 1.0  # rad/s, peak knee rate while folding or unfolding
STEER_RATE = 3.0  # rad/s, steering target rate limit
STEER_GATE = 0.1  # rad, steering error above which the speed is held
WHEEL_HOLD_GAIN = 20.0  # 1/s, wheel angle -> speed target when holding
MAX_ACCEL = np.array([1.0, 1.0, 2.0])  # m/s^2, m/s^2, rad/s^2 (command)

# Chair joint rate bounds, CHAIR_JOINTS order (rad/s; the slider m/s).
CHAIR_RATE = np.array([0.35, 0.1, 0.5, 0.35, 0.5, 0.5, 0.5, 0.5])
SEAT_PITCH_RATE = math.radians(10.0)  # rad/s, peak planned seat pitch rate
FORWARD_TILT = math.radians(20.0)  # rad, chair arm pitched forward
RECLINE = math.radians(20.0)  # rad, seat tilted back; backrest, footrest

# Bounds the mode changes keep (tests/test_wheeled.py measures them on flat
# floor with a 57 kg passenger): trunk roll and pitch, and the seat's pitch
# (passenger frame, nose-up positive) from level, at every physics step.
TRANSITION_MAX_TILT = math.radians(3.0)  # rad
TRANSITION_MAX_SEAT_PITCH = math.radians(5.0)  # rad
# Chair pose changes: the measured seat pitch stays inside the two poses'
# values widened by this, and ends this close to the target's (the servos
# sag ~0.2 deg ascent and ~1.8 deg descent under a 57 kg passenger).
CHAIR_PITCH_TOL = math.radians(2.5)  # rad
# The measured seat pitch rate (over 20 ms) stays under this many times
# SEAT_PITCH_RATE: servo lag and the trunk's own pitch add a few percent.
SEAT_PITCH_RATE_SLACK = 1.15


@dataclasses.dataclass(frozen=True)
class WheelGeometry:
  """Wheel layout in the trunk frame (m), LEGS order, thighs vertical."""

  steer_axis: np.ndarray  # (4, 2) xy of the thigh-yaw axes
  wheel_offset: np.ndarray  # (4,) wheel centre left of the axis at steer 0
  radius: float  # wheel sphere
  knee_depth: float  # hip-pitch axis -> knee (wheel) axis
  shank: float  # knee -> toe centre
  toe_radius: float
  shank_radius: float
  knee_limit: float  # rad, lower knee limit

  @classmethod
  def from_model(cls, model: mujoco.MjModel) -> "WheelGeometry":
    axes, offsets = [], []
    for leg in constants.LEGS:
      pos = sum(
          model.body(f"{leg}_{b}").pos for b in ("hip", "upper1", "upper2")
      )
      axes.append(pos[:2])
      offsets.append(model.body(f"{leg}_wheel").pos[1])
    leg = constants.LEGS[0]
    upper2, wheel = model.body(f"{leg}_upper2"), model.body(f"{leg}_wheel")
    return cls(
        steer_axis=np.array(axes),
        wheel_offset=np.array(offsets),
        radius=float(model.geom(f"{leg}_wheel").size[0]),
        knee_depth=float(-(upper2.pos[2] + wheel.pos[2])),
        shank=float(-model.body(f"{leg}_toe").pos[2]),
        toe_radius=float(model.geom(f"{leg}_toe").size[0]),
        shank_radius=float(model.geom(f"{leg}_shank").size[0]),
        knee_limit=float(model.joint(f"{leg}_lower").range[0]),
    )

  @property
  def ride_height(self) -> float:
    """Trunk origin above the floor in the wheeled posture (m)."""
    return self.knee_depth + self.radius

  @property
  def fold_knee(self) -> float:
    """Knee angle of the wheeled posture (rad)."""
    return self.knee_limit + KNEE_FOLD_MARGIN

  @property
  def touch_knee(self) -> float:
    """Knee angle with the thigh vertical, toe on the floor, wheel clear."""
    lift = self.radius + HANDOVER_GAP - self.toe_radius
    return -math.acos(lift / self.shank)

  @property
  def toe_reach(self) -> float:
    """Toe ahead of its wheel when both stand on the floor (m)."""
    return self.shank * math.sin(-self.touch_knee)

  def toe_clearance(self, knee: float) -> float:
    """Toe sphere bottom above the floor, thigh vertical, wheel down (m)."""
    return self.radius - self.shank * math.cos(knee) - self.toe_radius

  def shank_clearance(self, knee: float) -> float:
    """Shank capsule bottom above the floor, thigh vertical, wheel down."""
    low = min(0.0, -self.shank * math.cos(knee))
    return self.radius + low - self.shank_radius


@functools.lru_cache(maxsize=None)
def default_geometry() -> WheelGeometry:
  """The wheel layout of models/quadchair/quadchair.xml."""
  return WheelGeometry.from_model(
      mujoco.MjModel.from_xml_path(str(constants.ROBOT_XML))
  )


# ---------------------------------------------------------------------------
# Postures
# ---------------------------------------------------------------------------


def wheel_leg_angles(geom: WheelGeometry) -> np.ndarray:
  """(4, 4) [hip, upper1, upper2, lower] of the wheeled posture (rad)."""
  q = np.zeros((4, 4))
  q[:, 3] = geom.fold_knee
  return q


def walk_leg_angles(stance=posture.NOMINAL_FEET) -> np.ndarray:
  """(4, 4) [hip, upper1, upper2, lower] of a walking stance (rad).

  `stance`: (4, 3) toe centres in the trunk frame (m), by default the home
  stance; the env may shift it fore/aft (its `stance_shift_x`).
  """
  q, ok = kinematics.inverse(np.asarray(stance), kinematics.default_geometry())
  assert np.all(np.asarray(ok)), "the walking stance must be reachable"
  q = np.asarray(q)
  return np.stack([q[:, 0], q[:, 1], np.zeros(4), q[:, 2]], axis=-1)


def handover_thigh(geom: WheelGeometry, com_x: float) -> float:
  """Hip pitch (rad) of the handover pose for a centre of mass at `com_x`.

  At the handover the toes stand `toe_reach` ahead of the wheels; swinging
  the thighs back by the returned angle places the COM (m, trunk frame)
  midway between the rear toes' line and the front wheels' line, so the
  toes alone and the wheels alone both support it with equal margins.
  """
  s = (geom.toe_reach - 2.0 * com_x) / (2.0 * geom.knee_depth)
  return float(math.asin(np.clip(s, 0.0, math.sin(math.radians(60.0)))))


def _handover_angles(geom: WheelGeometry, thigh: float) -> np.ndarray:
  """Toes on the floor, wheels HANDOVER_GAP above it, thighs at `thigh`."""
  q = np.zeros((4, 4))
  q[:, 1] = thigh
  q[:, 3] = geom.touch_knee - thigh
  return q


def _kneel_angles(geom: WheelGeometry, thigh: float) -> np.ndarray:
  """On the wheels with the knees folded and the thighs at `thigh`."""
  q = wheel_leg_angles(geom)
  q[:, 1] = thigh
  return q


def wheel_qpos(geom: WheelGeometry, pos_xy, yaw: float,
               descent: bool = False) -> np.ndarray:
  """Full qpos (35,): wheeled posture at plan position `pos_xy`, heading."""
  quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
  q = wheel_leg_angles(geom)
  legs = np.zeros((4, 5))
  legs[:, :4] = q
  chair = chair_pose("ride", descent)
  return np.concatenate([
      [pos_xy[0], pos_xy[1], geom.ride_height], quat, legs.reshape(-1), chair
  ])


# ---------------------------------------------------------------------------
# Rate-bounded interpolation
# ---------------------------------------------------------------------------

_QUINTIC_PEAK = 1.875  # max of d/du (10u^3 - 15u^4 + 6u^5)


def _quintic(u):
  u = np.clip(u, 0.0, 1.0)
  return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


@dataclasses.dataclass(frozen=True)
class Ramp:
  """Minimum-jerk path from `start` to `end` with per-element peak rates.

  The duration is the shortest for which no element moves faster than its
  `rate` (units/s); every element follows the same time scaling, so any
  linear combination of them (e.g. the seat pitch) moves monotonically.
  """

  start: np.ndarray
  end: np.ndarray
  duration: float  # s

  @classmethod
  def between(cls, start, end, rate) -> "Ramp":
    start, end = np.asarray(start, float), np.asarray(end, float)
    need = np.abs(end - start) * _QUINTIC_PEAK / np.asarray(rate, float)
    return cls(start, end, float(np.max(need, initial=0.0)))

  def __call__(self, t: float) -> np.ndarray:
    if self.duration <= 0:
      return self.end.copy()
    s = _quintic(t / self.duration)
    return self.start + s * (self.end - self.start)


# ---------------------------------------------------------------------------
# Chair poses (paper figure 2)
# ---------------------------------------------------------------------------


def chair_pose(name: str, descent: bool = False) -> np.ndarray:
  """(8,) chair targets, CHAIR_JOINTS order, for a named pose.

  ride: the riding pose of the stair tasks (slider back, seat level; the
  seat turned 180 deg in descent). forward_tilt (ascent only): the chair arm
  pitched forward by FORWARD_TILT, the passenger leans forward; in descent
  the seat faces backwards and the arm (0..45 deg, rear up) can only tilt
  the passenger back. recline: the seat tilted back by RECLINE, the
  backrest reclined and the footrest raised by the same angle. On level
  ground the seat pitch (`chair_seat_pitch`) is 0, -FORWARD_TILT, +RECLINE.
  """
  q = np.array(posture.CHAIR_DESCENT if descent else posture.CHAIR_ASCENT)
  if name == "ride":
    return q
  if name == "forward_tilt":
    if descent:
      raise ValueError(
          "forward_tilt needs the seat facing forwards: the chair arm"
          " (0..45 deg, rear up) reclines a passenger turned for descent"
      )
    q[0] = FORWARD_TILT
    return q
  if name == "recline":
    q[3] = -RECLINE  # seat tilt: negative is nose-up
    q[4] = RECLINE  # backrest: positive reclines
    q[5] = -RECLINE  # footrest: negative raises it forward
    return q
  raise ValueError(
      f"unknown chair pose {name!r}: use ride, forward_tilt or recline"
  )


def chair_seat_pitch(q, descent: bool = False) -> float:
  """Nose-up seat pitch (rad, passenger frame) of chair targets, level trunk.

  The arm pitches the seat's front down when the seat faces forwards and
  up when it is turned 180 deg (descent); the seat tilt always reclines.
  """
  arm = -q[0] if not descent else q[0]
  return float(arm - q[3])


def chair_transition(start, end, descent: bool = False) -> Ramp:
  """Rate-bounded chair move between two (8,) target vectors.

  Every joint stays under CHAIR_RATE and the planned seat pitch under
  SEAT_PITCH_RATE; the seat pitch moves monotonically between its values.
  """
  ramp = Ramp.between(start, end, CHAIR_RATE)
  dp = abs(chair_seat_pitch(end, descent) - chair_seat_pitch(start, descent))
  need = dp * _QUINTIC_PEAK / SEAT_PITCH_RATE
  if need > ramp.duration:
    ramp = Ramp(ramp.start, ramp.end, need)
  return ramp


# ---------------------------------------------------------------------------
# Walk <-> wheel
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Transition:
  """Leg joint targets over time for a mode change, sampled densely."""

  phases: tuple[str, ...]
  wheel_modes: tuple[str, ...]  # per phase: "free" (no torque) or "hold"
  phase_ends: np.ndarray  # (P,) s
  times: np.ndarray  # (K,) s, increasing, from 0 to the duration
  legs: np.ndarray  # (K, 4, 4) [hip, upper1, upper2, lower] (rad)

  @property
  def duration(self) -> float:
    return float(self.times[-1])

  def targets(self, t: float) -> np.ndarray:
    """(4, 4) joint targets at time `t` (s), held after the end."""
    flat = self.legs.reshape(len(self.times), -1)
    out = [np.interp(t, self.times, flat[:, i]) for i in range(flat.shape[1])]
    return np.array(out).reshape(4, 4)

  def _index(self, t: float) -> int:
    i = int(np.searchsorted(self.phase_ends, t, side="left"))
    return min(i, len(self.phases) - 1)

  def phase(self, t: float) -> str:
    return self.phases[self._index(t)]

  def wheel_mode(self, t: float) -> str:
    return self.wheel_modes[self._index(t)]


_SAMPLE_DT = 0.005  # s, transition sampling


def _joint_phase(q0, q1, rate):
  ramp = Ramp.between(q0, q1, rate)
  t = np.arange(0.0, ramp.duration + _SAMPLE_DT, _SAMPLE_DT)
  return t, np.stack([ramp(x) for x in t])


def _feet_phase(feet0, feet1, speed):
  """Toes from `feet0` to `feet1` (trunk frame) along straight lines."""
  dist = np.linalg.norm(np.asarray(feet1) - np.asarray(feet0), axis=-1)
  ramp = Ramp(np.asarray(feet0), np.asarray(feet1),
              float(np.max(dist)) * _QUINTIC_PEAK / speed)
  t = np.arange(0.0, ramp.duration + _SAMPLE_DT, _SAMPLE_DT)
  feet = np.stack([ramp(x) for x in t])
  q, ok = kinematics.inverse(feet, kinematics.default_geometry())
  q, ok = np.asarray(q), np.asarray(ok)
  assert np.all(ok), "transition feet must stay reachable"
  legs = np.stack([q[..., 0], q[..., 1], np.zeros(q.shape[:-1]), q[..., 2]],
                  axis=-1)
  return t, legs


def _chain(named):
  """Joins (name, wheel mode, (times, legs)) phases into a Transition."""
  phases, modes, ends, times, legs, t0 = [], [], [], [], [], 0.0
  for name, mode, (t, q) in named:
    first = not times
    phases.append(name)
    modes.append(mode)
    times.append(t + t0 if first else t[1:] + t0)
    legs.append(q if first else q[1:])
    t0 += float(t[-1])
    ends.append(t0)
  return Transition(tuple(phases), tuple(modes), np.array(ends),
                    np.concatenate(times), np.concatenate(legs))


def _feet(q4) -> np.ndarray:
  return np.asarray(kinematics.forward(q4[:, [0, 1, 3]],
                                       kinematics.default_geometry()))


def _joint_rates(geom: WheelGeometry) -> np.ndarray:
  """(4, 4) peak joint rates: the hip pitch swings the trunk at WHEEL_SPEED."""
  rate = np.full((4, 4), KNEE_RATE)
  rate[:, 1] = WHEEL_SPEED / geom.knee_depth
  return rate


def walk_to_wheel(geom: WheelGeometry, stance=posture.NOMINAL_FEET,
                  com_x: float = 0.0) -> Transition:
  """Walking stance -> wheeled posture.

  shift_back: the toes stay planted while the trunk slides back (and
  lowers) over them into the handover pose; fold: the knees fold, the toes
  lift and the wheels take the load; straighten: the thighs swing to
  vertical over the braked wheels.
  """
  thigh = handover_thigh(geom, com_x)
  hand, kneel = _handover_angles(geom, thigh), _kneel_angles(geom, thigh)
  rate = _joint_rates(geom)
  return _chain([
      ("shift_back", "free",
       _feet_phase(np.asarray(stance), _feet(hand), FOOT_SPEED)),
      ("fold", "hold", _joint_phase(hand, kneel, rate)),
      ("straighten", "hold",
       _joint_phase(kneel, wheel_leg_angles(geom), rate)),
  ])


def wheel_to_walk(geom: WheelGeometry, stance=posture.NOMINAL_FEET,
                  com_x: float = 0.0) -> Transition:
  """Wheeled posture -> walking stance, `walk_to_wheel` played backwards.

  bend: the thighs swing back over the braked wheels; unfold: the toes come
  down ahead of the wheels and take the load; shift_forward: the toes stay
  planted while the trunk slides forward over them into the stance.
  """
  thigh = handover_thigh(geom, com_x)
  hand, kneel = _handover_angles(geom, thigh), _kneel_angles(geom, thigh)
  rate = _joint_rates(geom)
  return _chain([
      ("bend", "hold", _joint_phase(wheel_leg_angles(geom), kneel, rate)),
      ("unfold", "hold", _joint_phase(kneel, hand, rate)),
      ("shift_forward", "free",
       _feet_phase(_feet(hand), np.asarray(stance), FOOT_SPEED)),
  ])


def walk_shift(geom: WheelGeometry, stance=posture.NOMINAL_FEET) -> float:
  """Forward trunk travel (m), wheeled -> walking (the reverse: backwards).

  Over the braked wheels the trunk moves forward by the knees' backward
  swing, over the planted toes by the toes' backward move in the trunk
  frame; together that is the toes' handover position with thighs vertical
  minus their stance position, whatever the handover thigh angle. Each toe
  sphere also rolls forward by its radius times its shank's pitch change.
  """
  hand, walk = _handover_angles(geom, 0.0), walk_leg_angles(stance)
  dx = np.mean(_feet(hand)[:, 0] - np.asarray(stance)[:, 0])
  pitch = (walk[:, 1] + walk[:, 3]) - (hand[:, 1] + hand[:, 3])
  return float(dx + geom.toe_radius * np.mean(pitch))


def com_x(model: mujoco.MjModel, data: mujoco.MjData, trunk: int) -> float:
  """The whole robot's centre of mass ahead of the trunk origin (m).

  Summed from body_mass (data.subtree_com would divide by the compiled
  subtree mass, stale once the passenger mass is changed in place).
  """
  robot = model.body_rootid == trunk
  mass = model.body_mass[robot]
  com = mass @ data.xipos[robot] / np.sum(mass)
  rot = data.xmat[trunk].reshape(3, 3)
  return float((rot.T @ (com - data.xpos[trunk]))[0])


# ---------------------------------------------------------------------------
# Swerve drive
# ---------------------------------------------------------------------------


def _wrap(a):
  return (a + math.pi) % (2 * math.pi) - math.pi


def contact_points(geom: WheelGeometry, steer) -> np.ndarray:
  """(4, 2) wheel contact points in the trunk frame for steering angles."""
  steer = np.asarray(steer, float)
  c, s = np.cos(steer), np.sin(steer)
  o = geom.wheel_offset
  return geom.steer_axis + np.stack([-s * o, c * o], axis=-1)


def swerve(geom: WheelGeometry, twist, steer_now, tol: float = 1e-6):
  """Steering angles and wheel surface speeds for a body twist.

  Args:
    geom: wheel layout.
    twist: (vx, vy, wz) of the trunk origin in the trunk frame (m/s, rad/s).
    steer_now: (4,) current steering angles (rad); a wheel keeps its angle
      where the twist asks nothing of it.
    tol: speeds below this (m/s) count as zero.

  Returns:
    steer: (4,) angles in the joint range [-pi/2, pi/2], each within pi/2 of
      `steer_now` (the wheel speed is negated instead of turning further).
    speed: (4,) signed wheel surface speeds (m/s) along the wheel heading.
  """
  vx, vy, wz = (float(x) for x in twist)
  cur = np.asarray(steer_now, float)
  side = np.sign(geom.wheel_offset)
  steer, speed = cur.copy(), np.zeros(4)
  for _ in range(4):  # the contact point depends on the steering angle
    p = contact_points(geom, steer)
    v = np.stack([vx - wz * p[:, 1], vy + wz * p[:, 0]], axis=-1)
    norm = np.hypot(v[:, 0], v[:, 1])
    # The heading nearest the current angle (at most pi/2 away; the wheel
    # speed flips instead), a tie from straight ahead folding the toe out.
    d = _wrap(np.arctan2(v[:, 1], v[:, 0]) - cur)
    sign = np.ones(4)
    far = np.abs(d) > math.pi / 2 + 1e-9
    d, sign = np.where(far, d - np.copysign(math.pi, d), d), np.where(
        far, -1.0, sign)
    tie = (np.abs(cur) < 1e-9) & (np.abs(np.abs(d) - math.pi / 2) < 1e-9)
    flip = tie & (np.sign(d) != side)
    d, sign = np.where(flip, -d, d), np.where(flip, -sign, sign)
    cand = cur + d
    moving = norm >= tol
    steer = np.where(moving, np.clip(cand, -math.pi / 2, math.pi / 2), cur)
    speed = np.where(moving, sign * norm * np.cos(cand - steer), 0.0)
  return steer, speed


class SwerveDrive:
  """Rule-based wheeled driving: body twist command -> steering, wheels.

  The command is slewed at MAX_ACCEL, steering targets at STEER_RATE; each
  wheel's speed is the desired contact velocity projected on the heading it
  actually has, plus the rolling its own steering motion needs.
  """

  def __init__(self, geom: WheelGeometry, steer=None):
    self.geom = geom
    self.steer = np.zeros(4) if steer is None else np.array(steer, float)
    self.twist = np.zeros(3)

  def step(self, command, dt: float):
    """Advances `dt` s toward `command`; returns (steer (4,), rad/s (4,))."""
    g = self.geom
    dv = np.clip(np.asarray(command, float) - self.twist, -MAX_ACCEL * dt,
                 MAX_ACCEL * dt)
    twist = self.twist + dv
    want, _ = swerve(g, twist, self.steer)
    # Speed up only once the wheels point (nearly) where the new twist needs
    # them; meanwhile they steer there at the held speed.
    if np.max(np.abs(want - self.steer)) > STEER_GATE and np.sum(
        np.abs(twist)) > np.sum(np.abs(self.twist)):
      twist = self.twist
    self.twist = twist
    new = self.steer + np.clip(want - self.steer, -STEER_RATE * dt,
                               STEER_RATE * dt)
    rate = (new - self.steer) / dt
    self.steer = new
    p = contact_points(g, new)
    vx, vy, wz = self.twist
    v = np.stack([vx - wz * p[:, 1], vy + wz * p[:, 0]], axis=-1)
    heading = np.stack([np.cos(new), np.sin(new)], axis=-1)
    surface = np.sum(v * heading, axis=-1) - g.wheel_offset * rate
    return new.copy(), surface / g.radius

  def park(self, dt: float):
    """Brakes to a stop, then steers straight: (steer, rad/s, parked)."""
    if np.any(self.twist != 0.0):
      steer, speed = self.step(np.zeros(3), dt)
      return steer, speed, False
    new = self.steer - np.clip(self.steer, -STEER_RATE * dt, STEER_RATE * dt)
    rate = (new - self.steer) / dt
    self.steer = new
    speed = -self.geom.wheel_offset * rate / self.geom.radius
    return new.copy(), speed, bool(np.all(new == 0.0))


def hold_speed(angle, hold_angle) -> np.ndarray:
  """Wheel speed targets (rad/s) that hold the wheels at `hold_angle`."""
  return -WHEEL_HOLD_GAIN * (np.asarray(angle) - np.asarray(hold_angle))


# ---------------------------------------------------------------------------
# Writing targets into MuJoCo
# ---------------------------------------------------------------------------


def set_legs(data: mujoco.MjData, ids, legs) -> None:
  """Writes (4, 4) [hip, upper1, upper2, lower] targets into data.ctrl."""
  data.ctrl[ids.leg_act.reshape(-1)] = np.asarray(legs).reshape(-1)


def set_wheels(data: mujoco.MjData, ids, speeds) -> None:
  """Writes (4,) wheel speed targets (rad/s) into data.ctrl."""
  data.ctrl[ids.wheel_act] = np.asarray(speeds)


def set_chair(data: mujoco.MjData, ids, chair) -> None:
  """Writes (8,) chair targets (CHAIR_JOINTS order) into data.ctrl."""
  data.ctrl[ids.chair_act] = np.asarray(chair)


# ---------------------------------------------------------------------------
# Measuring and playing in MuJoCo
# ---------------------------------------------------------------------------


def roll_pitch(rot) -> tuple[float, float]:
  """Left-up roll and nose-up pitch (rad) of a (3, 3) frame."""
  rot = np.asarray(rot).reshape(3, 3)
  pitch = math.asin(max(-1.0, min(1.0, rot[2, 0])))
  roll = math.asin(max(-1.0, min(1.0, rot[2, 1])))
  return roll, pitch


class LegContacts:
  """Which legs touch the scene (toe, shank or wheel), from data.contact."""

  def __init__(self, model: mujoco.MjModel):
    self._leg = np.full(model.ngeom, -1)
    for i, leg in enumerate(constants.LEGS):
      for name in (f"{leg}_toe", f"{leg}_shank", f"{leg}_wheel"):
        self._leg[model.geom(name).id] = i
    self._toe = np.array([model.geom(n).id for n in constants.TOE_GEOMS])
    self._wheel = np.array([model.geom(n).id for n in constants.WHEEL_GEOMS])

  def _touching(self, data: mujoco.MjData) -> np.ndarray:
    g = np.concatenate([data.contact.geom1[:data.ncon],
                        data.contact.geom2[:data.ncon]])
    return np.unique(g)

  def legs(self, data: mujoco.MjData) -> np.ndarray:
    """(4,) bool: the leg has a contact."""
    out = np.zeros(4, bool)
    leg = self._leg[self._touching(data)]
    out[leg[leg >= 0]] = True
    return out

  def wheels(self, data: mujoco.MjData) -> np.ndarray:
    """(4,) bool: the wheel has a contact."""
    return np.isin(self._wheel, self._touching(data))

  def toes(self, data: mujoco.MjData) -> np.ndarray:
    """(4,) bool: the toe has a contact."""
    return np.isin(self._toe, self._touching(data))

  def toe_load(self, model: mujoco.MjModel, data: mujoco.MjData):
    """(4,) normal contact force on each toe (N)."""
    out = np.zeros(4)
    f6 = np.zeros(6)
    for i in range(data.ncon):
      c = data.contact[i]
      for g in (c.geom1, c.geom2):
        hit = np.flatnonzero(self._toe == g)
        if hit.size:
          mujoco.mj_contactForce(model, data, i, f6)
          out[hit[0]] += abs(f6[0])
    return out


def joint_addresses(model: mujoco.MjModel, names) -> tuple[np.ndarray, ...]:
  """(qpos addresses, dof addresses) of named 1-dof joints."""
  qadr = np.array([model.joint(n).qposadr[0] for n in names])
  dadr = np.array([model.joint(n).dofadr[0] for n in names])
  return qadr, dadr


# The joints of wheel_qpos's (35,) vector, in its (the MJCF's) order.
MJCF_QPOS_JOINTS = ((constants.ROOT_JOINT,) + tuple(
    f"{leg}_{j}" for leg in constants.LEGS
    for j in ("hip", "upper1", "upper2", "lower", "wheel"))
                    + constants.CHAIR_JOINTS)


def to_model_qpos(model, mjcf_qpos) -> np.ndarray:
  """A (35,) MJCF-ordered qpos laid out for `model`, joint by joint; joints
  the MJCF lacks (the seat suspension's slide) stay at 0."""
  out = np.zeros(model.nq)
  i = 0
  for name in MJCF_QPOS_JOINTS:
    joint = model.joint(name)
    n = 7 if joint.type[0] == mujoco.mjtJoint.mjJNT_FREE else 1
    out[joint.qposadr[0]:joint.qposadr[0] + n] = mjcf_qpos[i:i + n]
    i += n
  return out


def place_on_wheels(model, data, ids, geom: WheelGeometry, pos_xy,
                    yaw: float = 0.0, floor_z: float = 0.0,
                    descent: bool = False) -> None:
  """Resets `data` to the wheeled posture at rest, targets set to hold it."""
  mujoco.mj_resetData(model, data)
  data.qpos[:] = to_model_qpos(model, wheel_qpos(geom, pos_xy, yaw,
                                                 descent))
  data.qpos[2] += floor_z
  data.ctrl[:] = 0.0
  set_legs(data, ids, wheel_leg_angles(geom))
  set_chair(data, ids, chair_pose("ride", descent))
  mujoco.mj_forward(model, data)


class TransitionPlayer:
  """Writes a Transition's (and a chair Ramp's) targets into data.ctrl.

  The wheels roll freely (speed target = their speed: no torque) in the
  transition's "free" phases and are braked otherwise: each wheel keeps
  the world orientation it had when braking began (joint angle plus the
  hip pitch: the wheel hangs from the thigh), so its contact point stays
  put while the thigh swings over it instead of rolling r x the swing.
  """

  def __init__(self, model, data, ids, transition: Transition,
               chair: Ramp | None = None):
    self.data, self.ids = data, ids
    self.transition, self.chair = transition, chair
    self._q, self._v = joint_addresses(model, constants.WHEEL_JOINTS)
    self._thigh, _ = joint_addresses(
        model, [f"{leg}_upper1" for leg in constants.LEGS])
    self._hold = self._wheel_pitch()

  def _wheel_pitch(self) -> np.ndarray:
    """(4,) wheel angle + hip pitch (rad): the wheel's pitch in the trunk."""
    d = self.data
    return d.qpos[self._q] + d.qpos[self._thigh]

  @property
  def duration(self) -> float:
    """Seconds until the legs and the chair have both arrived."""
    chair = 0.0 if self.chair is None else self.chair.duration
    return max(self.transition.duration, chair)

  def apply(self, t: float) -> None:
    d, tr = self.data, self.transition
    set_legs(d, self.ids, tr.targets(t))
    if self.chair is not None:
      set_chair(d, self.ids, self.chair(t))
    if tr.wheel_mode(t) == "hold":
      set_wheels(d, self.ids, hold_speed(self._wheel_pitch(), self._hold))
    else:
      self._hold = self._wheel_pitch()
      set_wheels(d, self.ids, d.qvel[self._v])


def drive_targets(data, ids, geom: WheelGeometry, steer, wheel_speed,
                  chair=None) -> None:
  """Wheeled posture with steering `steer` (4,), wheel rad/s (4,)."""
  legs = wheel_leg_angles(geom)
  legs[:, 2] = steer
  set_legs(data, ids, legs)
  set_wheels(data, ids, wheel_speed)
  if chair is not None:
    set_chair(data, ids, chair)
