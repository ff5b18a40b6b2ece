"""The chair's transformation rule on stairs (paper 3.1, reference section 2).

Ascent: the chair arm pitches against the trunk's nose-up pitch so the seat
stays level (the arm reaches 45 deg). Descent: the robot walks backwards, so
the seat is turned 180 deg to face the travel direction; the arm levels the
seat the same way and the slider moves the passenger towards the uphill end
as the pitch grows, (1 - pitch / 45 deg) x 0.325 m (the reference's rule).
The trunk pitch is low-pass filtered first so the seat does not follow the
gait's step-by-step rocking.

While walking the seat may also recline (`recline`, the seat-tilt joint
tilting it back): that lifts the footrest and the passenger's feet, which
sit 0.25 m above the ground 0.35 m ahead of the front toes, over the treads
of the first steps, before the trunk has pitched with the flight
(experiments/learnability.md); 0 keeps the paper's level seat.
"""

import jax.numpy as jp
import ml_collections

from quadchair import posture


def default_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.leveling = True
  c.arm_max = 0.7854  # rad, the arm's range
  c.pitch_filter_tau = 0.2  # s, low-pass on the trunk pitch
  c.recline = 0.0  # rad, seat tilted back while walking (joint range 45 deg)
  return c


def check(c) -> None:
  if not 0.0 <= c.recline <= 0.7854:
    raise ValueError(
        f"chair.recline={c.recline} rad: the seat tilts back 0 .. 0.785 rad"
    )


def filter_pitch(c, filtered, pitch, dt):
  """One step of the first-order low-pass on the nose-up pitch (rad)."""
  alpha = min(dt / max(c.pitch_filter_tau, 1e-6), 1.0)
  return filtered + alpha * (pitch - filtered)


def targets(c, pitch_up, descent: bool):
  """(8,) chair joint targets (CHAIR_JOINTS order) for a filtered pitch."""
  base = jp.asarray(posture.CHAIR_DESCENT if descent else posture.CHAIR_ASCENT)
  base = base.at[3].set(-c.recline)  # chair_seat_tilt: negative tilts back
  if not c.leveling:
    return base
  arm = jp.clip(pitch_up, 0.0, c.arm_max)
  out = base.at[0].set(arm)
  if descent:
    out = out.at[1].set((1.0 - arm / c.arm_max) * posture.SLIDER_RIDE)
  return out
