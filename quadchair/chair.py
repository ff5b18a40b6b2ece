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
the seat instead (experiments/seat_level.md: 3-4 deg peak on the flight,
against 9-10 with the arm alone). The seat's nose-up pitch in its own frame
is s (pitch - arm) - tilt, s = +1 facing forwards and -1 turned for descent
(checked in C MuJoCo by tests/test_chair.py), so the tilt target is
s (pitch - arm) - recline, clipped to the joint's 0..45 deg back.

While walking the seat may also recline (`recline`, the seat-tilt joint
tilting it back): that lifts the footrest and the passenger's feet, which
sit 0.25 m above the ground 0.35 m ahead of the front toes, over the treads
of the first steps, before the trunk has pitched with the flight
(experiments/learnability.md); 0 keeps the paper's level seat.

`suspension` (ours, issue 18) puts the seat on a soft, levelled spring
(`quadchair.suspension`).
"""

import jax.numpy as jp
import ml_collections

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
  c.suspension = suspension.default_config()  # the seat's spring
  return c


def check(c) -> None:
  if not 0.0 <= c.recline <= TILT_MAX:
    raise ValueError(
        f"chair.recline={c.recline} rad: the seat tilts back 0 .. 0.785 rad"
    )
  suspension.check(c.suspension)


def filter_pitch(c, filtered, pitch, dt):
  """One step of the first-order low-pass on the nose-up pitch (rad)."""
  alpha = min(dt / max(c.pitch_filter_tau, 1e-6), 1.0)
  return filtered + alpha * (pitch - filtered)


def targets(c, pitch_filtered, pitch, descent: bool, arm_angle):
  """(8,) chair joint targets (CHAIR_JOINTS order) for the trunk's nose-up
  pitch, low-passed (`filter_pitch`) and as measured, and the arm's measured
  angle (rad)."""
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
    tilt = facing * (pitch - arm_angle) - c.recline
    out = out.at[3].set(jp.clip(tilt, -TILT_MAX, 0.0))
  return out
