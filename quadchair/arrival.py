"""Arrival: an episode succeeds when the chair stands still in the goal.

The paper's episode ends the moment the trunk enters the goal region, at any
speed, so a policy may arrive running (the shipped ascent policy reached the
landing's goal at 2.2 m/s, and no whole trip could stop it afterwards). Here
the goal means arrival, as in position-target locomotion (Rudin et al. 2022)
and minimum-time goal reaching (anchors.md, "Arriving and stopping"):

  success: the trunk has stood inside the goal region with a speed below
    `stop_speed` (m/s, 3-D, the stairlift limit of EN 81-41) for `hold_s`
    seconds in a row, at decision rate. `hold_s = 0` is the paper's rule.

  the arrival fade: the navigation's speed command, like a NavMesh agent's
    arrival steering (Reynolds 1999). The PMTG's foot offsets, the TG's
    (stride and lift) and the policy's residuals alike, are scaled by
    `fade(d)`, 1 farther than `slow_radius` from the goal's centre and 0
    within `stop_radius` of it, linear between: the gait steps to a stop on
    the stance. At full amplitude the residuals (+-0.1 m) and frequency
    offsets (>= 1 Hz) cannot bring the gait below ~0.2 m/s, and with the
    TG faded alone the shipped policies' residuals kept the trunk shuffling
    at 0.1-0.3 m/s; the policy's part is the approach, at a speed it can
    stop from within the goal region. The policy sees it as the length of its
    navigation command (the observed twist), and the reward's speed target
    fades with it (`rewards.paper_terms`' `speed_scale`). The fade only falls within an
    episode (the env keeps its least value): a chair that overshoots the
    goal is not walked back by a TG that fades in again, it has failed to
    stop. `slow_radius = 0` turns it off.

The distance d to the goal's centre is the geodesic distance to the goal
region (0 inside) plus the plan distance to the centre capped at the
region's inner radius: continuous at the region's edge, the distance to the
centre along the approach outside, the plan distance inside.

Pure JAX, shared by the env's step and the CPU evaluator.
"""

import jax.numpy as jp
import ml_collections


def default_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.stop_speed = 0.15  # m/s, trunk speed that counts as standing
  c.hold_s = 1.0  # s standing in the goal region; 0 = success on entry
  c.slow_radius = 2.0  # m from the goal centre where the gait starts fading
  c.stop_radius = 0.3  # m from the goal centre where the gait is stopped
  return c


def check(c, episode_length_s: float) -> None:
  """One-line errors for arrival settings that cannot be met."""
  if not c.stop_speed > 0:
    raise ValueError(
        f"env.arrival.stop_speed={c.stop_speed}: a standing chair has speed"
        " 0, use a threshold > 0 (m/s)"
    )
  if not 0 <= c.hold_s < episode_length_s:
    raise ValueError(
        f"env.arrival.hold_s={c.hold_s}: use [0, episode_length_s="
        f"{episode_length_s}) s (0 = success on entering the goal)"
    )
  if not (c.slow_radius == 0 or 0 <= c.stop_radius < c.slow_radius):
    raise ValueError(
        f"env.arrival.stop_radius={c.stop_radius} m, slow_radius="
        f"{c.slow_radius} m: need 0 <= stop_radius < slow_radius (or"
        " slow_radius 0 for no fade)"
    )


def hold_steps(c, ctrl_dt: float) -> int:
  """Decisions the chair must stand in the goal (0: success on entry)."""
  return int(round(c.hold_s / ctrl_dt))


def centre_distance(geodesic, xy, centre, half):
  """Distance (m) to the goal's centre: the geodesic distance to the goal
  region plus the plan distance to the centre, capped at the region's inner
  radius `min(half)`."""
  inner = jp.min(half)
  return geodesic + jp.minimum(jp.linalg.norm(xy - centre), inner)


def fade(c, distance):
  """TG amplitude scale in [0, 1] at `distance` (m) from the goal centre."""
  if c.slow_radius == 0:
    return jp.ones_like(distance)
  span = c.slow_radius - c.stop_radius
  return jp.clip((distance - c.stop_radius) / span, 0.0, 1.0)


def standing(c, in_goal, speed):
  """True where the trunk stands in the goal region this decision."""
  return in_goal & (speed < c.stop_speed)


def update_hold(c, held, in_goal, speed):
  """Decisions in a row (int32) the chair has stood in the goal."""
  return jp.where(standing(c, in_goal, speed), held + 1, 0).astype(jp.int32)


def arrived(c, held, in_goal, ctrl_dt: float):
  """Success: stood `hold_s` in the goal (on entry if `hold_s` is 0)."""
  need = hold_steps(c, ctrl_dt)
  if need == 0:
    return in_goal
  return held >= need
