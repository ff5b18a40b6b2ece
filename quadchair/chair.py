"""The chair's transformation rule on stairs (paper 3.1, reference section 2).

Ascent: the chair arm pitches against the trunk's nose-up pitch so the seat
stays level (the arm reaches 45 deg). Descent: the robot walks backwards, so
the seat is turned 180 deg to face the travel direction; the arm levels the
seat the same way and the slider moves the passenger towards the uphill end
as the pitch grows, (1 - pitch / 45 deg) x 0.325 m (the reference's rule).
The trunk pitch is low-pass filtered first so the arm, which carries the
passenger's whole weight through its 0.4 m lever, does not follow the gait's
step-by-step rocking.

`tilt_leveling` (ours, issue 18) gives the seat-tilt joint the pitch the arm
leaves: the unfiltered pitch less the arm's measured angle, so the filter's
lag, the arm servo's lag under the passenger's load (up to 4.5 deg), the
rocking and a nose-down trunk (which the arm, 0..45 deg, cannot follow) tilt
the seat instead (experiments/seat_level/README.md: 3-4 deg peak on the
flight, against 9-10 with the arm alone). The seat's nose-up pitch in its
own frame is s (pitch - arm) - tilt, s = +1 facing forwards and -1 turned
for descent (checked in C MuJoCo by tests/test_chair.py), so the tilt
target is s (pitch - arm) - recline, clipped to the joint's 0..45 deg back.

While walking the seat may also recline (`recline`, the seat-tilt joint
tilting it back): that lifts the footrest and the passenger's feet, which
sit 0.25 m above the ground 0.35 m ahead of the front toes, over the treads
of the first steps, before the trunk has pitched with the flight
(experiments/learnability/README.md); 0 keeps the paper's level seat.

`tilt_skyhook` (ours, issue 18) makes the tilt servo a skyhook: it damps
the seat's pitch rate in the world instead of the joint's. A position servo
with the joint's damping d, tracking a target from the trunk's pose, pushes
the seat with d times the carrier's pitch rate (trunk gyro + arm encoder),
which is how the trot's pitching reached the seat
(experiments/seat_active/README.md). Adding (d h + c (h - tilt rate)) / kp
to the target, h the tilt rate that would hold the seat still in the world,
cancels that, so the joint's damping and c both damp the seat's own world
rate; the stiffness stays kp about the levelled posture. `feedback` reads
what it needs from MJX or C MuJoCo data alike.

`suspension` (ours, issue 18) puts the seat on a soft, levelled spring
and, where configured, on fore-aft and lateral springs
(`quadchair.suspension`; `feedback` reads their world axes).
"""

from typing import Any, NamedTuple

import jax.numpy as jp
import ml_collections
import mujoco
import numpy as np

from quadchair import posture
from quadchair import suspension

TILT_MAX = 0.7854  # rad, the seat-tilt joint's range back from level


def default_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.leveling = True
  c.arm_max = 0.7854  # rad, the arm's range
  c.pitch_filter_tau = 0.2  # s, low-pass on the trunk pitch
  c.recline = 0.0  # rad, seat tilted back while walking (joint range 45 deg)
  c.tilt_leveling = False  # the seat tilt takes the pitch the arm leaves
  c.tilt_skyhook = 0.0  # N m s/rad on the seat's world pitch rate; 0: off
  # (with tilt_leveling)
  c.suspension = suspension.default_config()  # the seat's spring
  return c


def check(c) -> None:
  if not 0.0 <= c.recline <= TILT_MAX:
    raise ValueError(
        f"chair.recline={c.recline} rad: the seat tilts back 0 .. 0.785 rad"
    )
  if not c.tilt_skyhook >= 0.0:
    raise ValueError(
        f"chair.tilt_skyhook={c.tilt_skyhook} N m s/rad: use a value >= 0"
    )
  if c.tilt_skyhook > 0 and not c.tilt_leveling:
    raise ValueError(
        f"chair.tilt_skyhook={c.tilt_skyhook} needs chair.tilt_leveling=True"
        " (the skyhook acts on the levelled tilt)"
    )
  suspension.check(c.suspension)


class Plant(NamedTuple):
  """Addresses and gains of the chair in a compiled model (`plant`)."""

  arm_qpos: int
  arm_dof: int
  tilt_dof: int
  trunk_pitch_dof: int  # the root free joint's angular y (trunk frame)
  trunk_vel_dof: int  # its linear x (world frame; y, z follow)
  seat_body: int
  slide_dof: int  # the suspension's slide; -1: none
  seat_parent: int  # the body the seat's slides move against (chair yaw)
  # (3, k) the axes of the seat's k horizontal slides (suspension.
  # HORIZONTAL present, in that order) in seat_parent's frame; k = 0, 1, 2
  horizontal_dirs: Any
  tilt_damping: float  # N m s/rad, the tilt joint's own damping
  tilt_kp: float  # N m/rad, the tilt servo's stiffness


class Feedback(NamedTuple):
  """What the chair's controllers measure before each control step."""

  arm_angle: Any  # rad, the arm's encoder
  carrier_rate: Any  # rad/s, trunk gyro (y) + arm encoder rate: the seat
  # carrier's turn about the trunk's y axis, positive nose down
  tilt_rate: Any  # rad/s, the seat-tilt joint's encoder rate
  seat_z: Any  # m, the seat body's height (xpos: one physics step behind)
  stroke_rate: Any  # m/s, the suspension slide's rate (0 without one)
  # (3, k) the horizontal slides' world axes (Plant.horizontal_dirs)
  horizontal_axes: Any
  trunk_vel: Any  # (3,) m/s, the trunk's linear velocity (world)

  @classmethod
  def at_rest(cls, arm_angle, horizontal: int = 0) -> "Feedback":
    """The arm at `arm_angle` (rad), nothing moving, the chair level
    (`horizontal`: how many horizontal slides the seat has)."""
    return cls(arm_angle, 0.0, 0.0, 0.0, 0.0,
               np.zeros((3, horizontal), np.float32),
               np.zeros(3, np.float32))


def plant(model: mujoco.MjModel, seat_body: int) -> Plant:
  joint = model.joint
  slide = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                            suspension.JOINT)
  tilt = joint("chair_seat_tilt").dofadr[0]
  root = int(model.jnt_dofadr[model.body_jntadr[model.body("trunk").id]])
  # The slides come before the tilt hinge in the seat body, so their axes
  # turn with the seat's parent and the body's fixed orientation only.
  local = np.zeros((3, 3))
  mujoco.mju_quat2Mat(local.reshape(-1), model.body_quat[seat_body])
  slides = [j for j in (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                          n) for n in suspension.HORIZONTAL)
            if j >= 0]
  dirs = np.stack([local @ model.jnt_axis[j] for j in slides], axis=-1
                  ) if slides else np.zeros((3, 0))
  return Plant(
      arm_qpos=int(joint("chair_arm").qposadr[0]),
      arm_dof=int(joint("chair_arm").dofadr[0]),
      tilt_dof=int(tilt),
      trunk_pitch_dof=root + 4,
      trunk_vel_dof=root,
      seat_body=seat_body,
      slide_dof=int(model.jnt_dofadr[slide]) if slide >= 0 else -1,
      seat_parent=int(model.body_parentid[seat_body]),
      horizontal_dirs=dirs,
      tilt_damping=float(model.dof_damping[tilt]),
      tilt_kp=float(model.actuator_gainprm[
          model.actuator("chair_seat_tilt").id, 0]),
  )


def feedback(data, p: Plant) -> Feedback:
  """`Feedback` from MJX `Data` or C `MjData` (same field names)."""
  qv = data.qvel
  return Feedback(
      arm_angle=data.qpos[p.arm_qpos],
      carrier_rate=qv[p.trunk_pitch_dof] + qv[p.arm_dof],
      tilt_rate=qv[p.tilt_dof],
      seat_z=data.xpos[p.seat_body, 2],
      stroke_rate=qv[p.slide_dof] if p.slide_dof >= 0 else 0.0 * qv[0],
      horizontal_axes=data.xmat[p.seat_parent].reshape(3, 3)
      @ p.horizontal_dirs,
      trunk_vel=qv[p.trunk_vel_dof:p.trunk_vel_dof + 3],
  )


def filter_pitch(c, filtered, pitch, dt):
  """One step of the first-order low-pass on the nose-up pitch (rad)."""
  alpha = min(dt / max(c.pitch_filter_tau, 1e-6), 1.0)
  return filtered + alpha * (pitch - filtered)


def targets(c, pitch_filtered, pitch, descent: bool, fb: Feedback,
            p: Plant | None = None):
  """(8,) chair joint targets (CHAIR_JOINTS order) for the trunk's nose-up
  pitch, low-passed (`filter_pitch`) and as measured, and the chair's
  measurements `fb` (the plant `p` is needed for `tilt_skyhook`)."""
  base = jp.asarray(posture.CHAIR_DESCENT if descent else posture.CHAIR_ASCENT)
  base = base.at[3].set(-c.recline)  # chair_seat_tilt: negative tilts back
  if not c.leveling:
    return base
  arm = jp.clip(pitch_filtered, 0.0, c.arm_max)
  out = base.at[0].set(arm)
  if descent:
    out = out.at[1].set((1.0 - arm / c.arm_max) * posture.SLIDER_RIDE)
  if c.tilt_leveling:
    facing = -1.0 if descent else 1.0
    tilt = facing * (pitch - fb.arm_angle) - c.recline
    if c.tilt_skyhook > 0:
      if p is None:
        raise ValueError("chair.tilt_skyhook needs the model's Plant")
      hold = -facing * fb.carrier_rate  # tilt rate: seat still in the world
      tilt = tilt + (p.tilt_damping * hold
                     + c.tilt_skyhook * (hold - fb.tilt_rate)) / p.tilt_kp
    out = out.at[3].set(jp.clip(tilt, -TILT_MAX, 0.0))
  return out
