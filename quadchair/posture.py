"""Named postures: the crouched walking stance (home) and the chair poses.

The home stance is the reference TG's stance (unity_reference.md 3.3): feet
0.44 m below the hips, front feet 0.083 m ahead of and rear feet 0.071 m
behind their ab/ad joints, in the leg plane (0.112 m outward).
"""

import math

import numpy as np

from quadchair import constants
from quadchair import kinematics

STANCE_DEPTH = 0.44  # m, feet below the hip axes
NOMINAL_FEET = np.array([
    [0.248 + 0.083, 0.144 + 0.112, -STANCE_DEPTH],
    [0.248 + 0.083, -(0.144 + 0.112), -STANCE_DEPTH],
    [-0.248 - 0.071, 0.144 + 0.112, -STANCE_DEPTH],
    [-0.248 - 0.071, -(0.144 + 0.112), -STANCE_DEPTH],
])
SLIDER_RIDE = 0.325  # m, chair slider in the riding position

# Chair joint targets, CHAIR_JOINTS order. Descent turns the seat to face the
# travel direction (the robot walks backwards, reference section 2).
CHAIR_ASCENT = np.array([0.0, SLIDER_RIDE, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
CHAIR_DESCENT = np.array([0.0, SLIDER_RIDE, math.pi, 0.0, 0.0, 0.0, 0.0, 0.0])


def home_leg_angles() -> np.ndarray:
  """(4, 3) [hip, upper1, lower] angles of the home stance."""
  q, ok = kinematics.inverse(NOMINAL_FEET, kinematics.default_geometry())
  assert np.all(ok), "home stance must be reachable"
  return np.asarray(q)


def leg_qpos(walk_angles: np.ndarray, steer=None) -> np.ndarray:
  """(20,) leg qpos [hip, upper1, upper2, lower, wheel] per leg."""
  steer = np.zeros(4) if steer is None else np.asarray(steer)
  q = np.zeros((4, 5))
  q[:, 0], q[:, 1], q[:, 3] = walk_angles[:, 0], walk_angles[:, 1], walk_angles[:, 2]
  q[:, 2] = steer
  return q.reshape(-1)


def home_qpos(pos, yaw: float, descent: bool = False) -> np.ndarray:
  """Full qpos (35,): root at `pos` with heading `yaw`, home stance."""
  quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
  chair = CHAIR_DESCENT if descent else CHAIR_ASCENT
  return np.concatenate(
      [np.asarray(pos, float), quat, leg_qpos(home_leg_angles()), chair]
  )


def home_ctrl(descent: bool = False) -> np.ndarray:
  """Actuator targets (28,) holding the home stance (wheels at rest)."""
  legs = leg_qpos(home_leg_angles()).reshape(4, 5)[:, :4].reshape(-1)
  chair = CHAIR_DESCENT if descent else CHAIR_ASCENT
  return np.concatenate([legs, np.zeros(4), chair])


assert len(constants.CHAIR_JOINTS) == len(CHAIR_ASCENT)
