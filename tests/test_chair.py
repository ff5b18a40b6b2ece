"""The chair's levelling rule against the MJCF's kinematics (C MuJoCo)."""

import math

import mujoco
import numpy as np
import pytest

from quadchair import chair
from quadchair import constants
from quadchair import scene
from quadchair import sensors


@pytest.fixture(scope="module")
def model():
  m, _ = scene.load("stairs", "ascent", sensors="toe")
  return m


def seat_pitch_up(m, trunk_pitch_up, chair_q):
  """Nose-up pitch (rad) of the seat site, trunk pitched about world y."""
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  half = -trunk_pitch_up / 2  # nose-up is a negative turn about +y
  d.qpos[3:7] = [math.cos(half), 0.0, math.sin(half), 0.0]
  for name, q in zip(constants.CHAIR_JOINTS, chair_q):
    d.qpos[m.jnt_qposadr[m.joint(name).id]] = q
  mujoco.mj_kinematics(m, d)
  rot = d.site_xmat[m.site(constants.SEAT_SITE).id].reshape(3, 3)
  return float(sensors.pitch_roll(rot)[0])


@pytest.mark.parametrize("descent", [False, True])
@pytest.mark.parametrize("pitch_deg, filtered_deg, arm_deg", [
    (0.0, 0.0, 0.0), (10.0, 4.0, 4.0), (22.0, 22.0, 18.5), (30.0, 18.0, 18.0),
    (-6.0, 0.0, 1.5), (5.0, 12.0, 9.0),
])
def test_tilt_levelling_holds_the_seat_at_its_recline(model, descent,
                                                      pitch_deg, filtered_deg,
                                                      arm_deg):
  c = chair.default_config()
  c.recline = 0.35
  c.tilt_leveling = True
  pitch, filtered, arm = (math.radians(x)
                          for x in (pitch_deg, filtered_deg, arm_deg))
  q = np.array(chair.targets(c, filtered, pitch, descent, chair.Feedback.at_rest(arm)))
  assert q[0] == pytest.approx(np.clip(filtered, 0.0, c.arm_max))
  assert -chair.TILT_MAX <= q[3] <= 0.0
  q[0] = arm  # the arm where it is (lagging its target), the tilt at target
  assert seat_pitch_up(model, pitch, q) == pytest.approx(c.recline, abs=1e-5)
  c.tilt_leveling = False  # the arm alone: its lag tilts the seat
  q = np.array(chair.targets(c, filtered, pitch, descent, chair.Feedback.at_rest(arm)))
  assert q[3] == pytest.approx(-c.recline)
  q[0] = arm
  facing = -1.0 if descent else 1.0
  assert seat_pitch_up(model, pitch, q) == pytest.approx(
      c.recline + facing * (pitch - arm), abs=1e-5)


def test_tilt_levelling_stops_at_the_joints_range():
  c = chair.default_config()
  c.recline = 0.35
  c.tilt_leveling = True
  # Nose down 34 deg: holding the recline would tilt back 54, past 45.
  q = np.asarray(chair.targets(c, 0.0, -0.6, False, chair.Feedback.at_rest(0.0)))
  assert q[3] == pytest.approx(-chair.TILT_MAX)
  # Nose up 34 deg with the arm still down: the seat can only come level.
  q = np.asarray(chair.targets(c, 0.0, 0.6, False, chair.Feedback.at_rest(0.0)))
  assert q[3] == pytest.approx(0.0)
