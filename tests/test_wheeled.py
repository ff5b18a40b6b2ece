"""Wheeled mode on flat floor in C MuJoCo, 57 kg aboard (issue 8).

Every number asserted here is measured in a simulation; the bounds are the
issue's (velocity tracking) or wheeled.py's module constants (transitions,
chair poses). The simulations are shared by module-scoped fixtures.
"""

import math

import mujoco
import numpy as np
import pytest

from quadchair import constants
from quadchair import posture
from quadchair import scene
from quadchair import stairs
from quadchair import wheeled

PASSENGER_KG = 57.0
DRIVE_S = 4.0  # s of driving per command
SETTLE_S = 0.5  # s on the wheels before anything is measured
COMMANDS = {
    "forward": (np.array([1.0, 0.0, 0.0]), 0, 0.10),
    "backward": (np.array([-1.0, 0.0, 0.0]), 0, 0.10),
    "turn": (np.array([0.0, 0.0, 0.5]), 2, 0.15),
    "sideways": (np.array([0.0, 0.3, 0.0]), 1, 0.15),
}
TRACK_AFTER_S = 2.0  # s, tracking is judged from here on
CROSS_SPEED = 0.03  # m/s, largest uncommanded trunk speed while tracking
CROSS_YAW_RATE = 0.03  # rad/s, largest uncommanded yaw rate
LEVEL_DRIVING = math.radians(1.0)  # rad, trunk roll/pitch while driving


def _flat():
  spec = stairs.StairSpec(kind="flat", floor_length=12.0,
                          landing_length=12.0, wall_height=0.0)
  model, built = scene.load(spec, "ascent")
  ids = scene.Ids.resolve(model, built)
  scene.set_passenger_mass(model, ids, PASSENGER_KG)
  return model, ids


class _Run:
  """One robot on the flat floor with per-step measurements."""

  def __init__(self, descent=False, x=0.0):
    self.model, self.ids = _flat()
    self.data = mujoco.MjData(self.model)
    self.geom = wheeled.WheelGeometry.from_model(self.model)
    self.contacts = wheeled.LegContacts(self.model)
    self.descent = descent
    wheeled.place_on_wheels(self.model, self.data, self.ids, self.geom,
                            (x, 0.0), 0.0, 0.0, descent)
    self.dt = self.model.opt.timestep
    self.log = {k: [] for k in ("t", "twist", "roll", "pitch", "seat", "z",
                                "legs", "wheels", "toes")}
    self.steps(SETTLE_S, record=False)

  def steps(self, seconds, before=None, record=True):
    d = self.data
    for k in range(int(round(seconds / self.dt))):
      if before is not None:
        before(k * self.dt)
      mujoco.mj_step(self.model, d)
      if record:
        self._record()

  def _record(self):
    d, lg = self.data, self.log
    rot = d.xmat[self.ids.trunk].reshape(3, 3)
    v = rot.T @ d.qvel[:3]
    wz = (rot @ d.qvel[3:6])[2]
    roll, pitch = wheeled.roll_pitch(rot)
    lg["t"].append(d.time)
    lg["twist"].append([v[0], v[1], wz])
    lg["roll"].append(roll)
    lg["pitch"].append(pitch)
    lg["seat"].append(wheeled.roll_pitch(d.xmat[self.ids.seat_body])[1])
    lg["z"].append(d.qpos[2])
    lg["legs"].append(self.contacts.legs(d))
    lg["wheels"].append(self.contacts.wheels(d))
    lg["toes"].append(self.contacts.toes(d))

  def array(self, key, since=0):
    return np.asarray(self.log[key][since:])


@pytest.fixture(scope="module")
def drives():
  out = {}
  for name, (cmd, _, _) in COMMANDS.items():
    run = _Run()
    drive = wheeled.SwerveDrive(run.geom)
    t0 = run.data.time

    def before(_, drive=drive, run=run, cmd=cmd):
      steer, speed = drive.step(cmd, run.dt)
      wheeled.drive_targets(run.data, run.ids, run.geom, steer, speed)

    run.steps(DRIVE_S, before)
    run.t0 = t0
    out[name] = run
  return out


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_drive_tracks_the_command(drives, name):
  run = drives[name]
  cmd, axis, tol = COMMANDS[name]
  t = run.array("t") - run.t0
  twist = run.array("twist")[t >= TRACK_AFTER_S]
  target = cmd[axis]
  err = np.abs(twist[:, axis] - target) / abs(target)
  assert np.max(err) <= tol, (
      f"{name}: {twist[:, axis].min():.3f}..{twist[:, axis].max():.3f}"
      f" for {target} (tolerance {tol:.0%})")
  others = [i for i in range(3) if i != axis]
  for i in others:
    bound = CROSS_YAW_RATE if i == 2 else CROSS_SPEED
    assert np.max(np.abs(twist[:, i])) <= bound, (name, i)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_drive_rolls_level_on_four_wheels(drives, name):
  run = drives[name]
  assert np.max(np.abs(run.array("roll"))) <= LEVEL_DRIVING
  assert np.max(np.abs(run.array("pitch"))) <= LEVEL_DRIVING
  assert np.all(run.array("wheels")), "a wheel left the floor"
  assert not np.any(run.array("toes")), "a toe touched the floor"


@pytest.mark.slow
def test_drive_reaches_speed_within_two_seconds_not_at_once(drives):
  run = drives["forward"]
  t = run.array("t") - run.t0
  vx = run.array("twist")[:, 0]
  # The command is slewed at MAX_ACCEL: no jump at the start.
  assert np.max(vx[t < 0.2]) < 0.3
  assert vx[np.searchsorted(t, TRACK_AFTER_S)] > 0.9


# ---------------------------------------------------------------------------
# Walk <-> wheel
# ---------------------------------------------------------------------------


def _play(run, tr, rest=0.5):
  player = wheeled.TransitionPlayer(run.model, run.data, run.ids, tr)
  start = len(run.log["t"])
  run.steps(player.duration + rest,
            lambda t: player.apply(min(t, player.duration)))
  return start


@pytest.fixture(scope="module", params=["ascent", "descent"])
def transitions(request):
  descent = request.param == "descent"
  run = _Run(descent=descent)
  com = wheeled.com_x(run.model, run.data, run.ids.trunk)
  x0 = run.data.qpos[0]
  to_walk = wheeled.wheel_to_walk(run.geom, posture.NOMINAL_FEET, com)
  walk_at = _play(run, to_walk)
  walk_end = len(run.log["t"])
  walk_x = run.data.qpos[0]
  walk_toes = run.array("toes", walk_end - 1)[0].copy()
  com = wheeled.com_x(run.model, run.data, run.ids.trunk)
  to_wheel = wheeled.walk_to_wheel(run.geom, posture.NOMINAL_FEET, com)
  wheel_at = _play(run, to_wheel)
  return {
      "run": run, "walk": (walk_at, walk_end), "wheel": (wheel_at, None),
      "shift": walk_x - x0, "back": run.data.qpos[0] - walk_x,
      "walk_toes": walk_toes, "predicted": wheeled.walk_shift(run.geom),
  }


@pytest.mark.slow
@pytest.mark.parametrize("which", ["walk", "wheel"])
def test_transition_keeps_trunk_and_seat_within_bounds(transitions, which):
  run = transitions["run"]
  a, b = transitions[which]
  roll = np.max(np.abs(run.array("roll")[a:b]))
  pitch = np.max(np.abs(run.array("pitch")[a:b]))
  seat = np.max(np.abs(run.array("seat")[a:b]))
  assert roll <= wheeled.TRANSITION_MAX_TILT, math.degrees(roll)
  assert pitch <= wheeled.TRANSITION_MAX_TILT, math.degrees(pitch)
  assert seat <= wheeled.TRANSITION_MAX_SEAT_PITCH, math.degrees(seat)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["walk", "wheel"])
def test_transition_keeps_four_legs_on_the_floor(transitions, which):
  run = transitions["run"]
  a, b = transitions[which]
  legs = run.array("legs")[a:b]
  lost = np.flatnonzero(~legs.all(axis=1))
  assert lost.size == 0, f"a leg lost the floor at steps {lost[:5]}"
  # No collapse (m): the descent handover lowers the trunk to ~0.38 m.
  z = run.array("z")[a:b]
  assert np.min(z) > 0.33 and np.max(z) < 0.52


@pytest.mark.slow
def test_transitions_end_in_the_right_posture(transitions):
  run = transitions["run"]
  # Walking: on the four toes, wheels clear; back on wheels: the reverse.
  assert np.all(transitions["walk_toes"])
  assert np.all(run.array("wheels", -1)[0])
  assert not np.any(run.array("toes", -1)[0])
  # The trunk moves by walk_shift forwards, and back again (m).
  assert abs(transitions["shift"] - transitions["predicted"]) < 0.03
  assert abs(transitions["back"] + transitions["predicted"]) < 0.03


def test_descent_handover_swings_the_thighs_further_back():
  geom = wheeled.default_geometry()
  forward_com, rear_com = 0.15, -0.05  # m, ascent and descent, 57 kg
  assert wheeled.handover_thigh(geom, rear_com) > wheeled.handover_thigh(
      geom, forward_com) > 0.0


# ---------------------------------------------------------------------------
# Chair poses
# ---------------------------------------------------------------------------

CHAIR_SEQUENCES = {
    "ascent": ("ride", "forward_tilt", "ride", "recline", "ride"),
    "descent": ("ride", "recline", "ride"),
}


@pytest.fixture(scope="module", params=sorted(CHAIR_SEQUENCES))
def chair_moves(request):
  descent = request.param == "descent"
  run = _Run(descent=descent)
  seq = CHAIR_SEQUENCES[request.param]
  moves = []
  for a, b in zip(seq[:-1], seq[1:]):
    qa, qb = (wheeled.chair_pose(n, descent) for n in (a, b))
    ramp = wheeled.chair_transition(qa, qb, descent)
    start = len(run.log["t"])
    run.steps(ramp.duration + 0.5,
              lambda t, r=ramp: wheeled.set_chair(run.data, run.ids, r(t)))
    moves.append((a, b, qa, qb, ramp, start, len(run.log["t"])))
  return run, descent, moves


@pytest.mark.slow
def test_chair_pose_seat_pitch_follows_the_documented_bounds(chair_moves):
  run, descent, moves = chair_moves
  seat = run.array("seat")
  for a, b, qa, qb, _, i, j in moves:
    p = seat[i:j]
    pa, pb = (wheeled.chair_seat_pitch(q, descent) for q in (qa, qb))
    tol = wheeled.CHAIR_PITCH_TOL
    assert min(pa, pb) - tol <= np.min(p), (a, b, math.degrees(np.min(p)))
    assert np.max(p) <= max(pa, pb) + tol, (a, b, math.degrees(np.max(p)))
    assert abs(p[-1] - pb) <= tol, (a, b, math.degrees(p[-1]))
    # Rate over 20 ms windows (rad/s).
    n = int(round(0.02 / run.dt))
    rate = np.abs(p[n:] - p[:-n]) / (n * run.dt)
    bound = wheeled.SEAT_PITCH_RATE_SLACK * wheeled.SEAT_PITCH_RATE
    assert np.max(rate) <= bound, (a, b, math.degrees(np.max(rate)))


@pytest.mark.slow
def test_chair_poses_reach_their_nominal_seat_pitch(chair_moves):
  _, descent, moves = chair_moves
  nominal = {"ride": 0.0, "forward_tilt": -wheeled.FORWARD_TILT,
             "recline": wheeled.RECLINE}
  for _, b, _, qb, _, _, _ in moves:
    assert wheeled.chair_seat_pitch(qb, descent) == pytest.approx(nominal[b])


@pytest.mark.slow
def test_chair_moves_keep_the_robot_level_on_its_wheels(chair_moves):
  run, _, _ = chair_moves
  assert np.max(np.abs(run.array("pitch"))) <= LEVEL_DRIVING
  assert np.all(run.array("wheels"))


def test_chair_ramp_respects_joint_rates_and_is_monotone():
  qa = wheeled.chair_pose("ride")
  qb = wheeled.chair_pose("recline")
  ramp = wheeled.chair_transition(qa, qb)
  t = np.linspace(0.0, ramp.duration, 2001)
  q = np.stack([ramp(x) for x in t])
  rate = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
  assert np.all(rate <= wheeled.CHAIR_RATE * 1.001)
  pitch = np.array([wheeled.chair_seat_pitch(x) for x in q])
  assert np.all(np.diff(pitch) >= -1e-12)
  seat_rate = np.abs(np.diff(pitch)) / np.diff(t)
  assert np.max(seat_rate) <= wheeled.SEAT_PITCH_RATE * 1.001


def test_forward_tilt_is_refused_for_the_turned_seat():
  with pytest.raises(ValueError, match="reclines"):
    wheeled.chair_pose("forward_tilt", descent=True)
  with pytest.raises(ValueError, match="unknown chair pose"):
    wheeled.chair_pose("lie_flat")


# ---------------------------------------------------------------------------
# Swerve kinematics (pure)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("twist", [(1.0, 0.0, 0.0), (0.0, 0.3, 0.0),
                                   (0.0, 0.0, 0.5), (0.6, -0.2, 0.3),
                                   (-0.8, 0.1, -0.4)])
def test_swerve_wheel_velocities_reproduce_the_twist(twist):
  geom = wheeled.default_geometry()
  steer, speed = wheeled.swerve(geom, twist, np.zeros(4))
  assert np.all(np.abs(steer) <= math.pi / 2 + 1e-9)
  p = wheeled.contact_points(geom, steer)
  v = speed[:, None] * np.stack([np.cos(steer), np.sin(steer)], axis=-1)
  # Least-squares rigid twist from the four contact velocities.
  rows, rhs = [], []
  for (x, y), (u, w) in zip(p, v):
    rows += [[1.0, 0.0, -y], [0.0, 1.0, x]]
    rhs += [u, w]
  fit = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
  np.testing.assert_allclose(fit, twist, atol=1e-6)


def test_wheeled_posture_clears_the_toes():
  geom = wheeled.default_geometry()
  assert geom.toe_clearance(geom.fold_knee) > 0.05
  assert geom.shank_clearance(geom.fold_knee) > 0.02
  assert geom.ride_height == pytest.approx(0.5)


def test_wheel_joints_are_velocity_driven_hinges_in_the_mjcf():
  model = scene.load_model_file(constants.ROBOT_XML)
  assert len(constants.WHEEL_JOINTS) == len(constants.LEGS) == 4
  for name in constants.WHEEL_JOINTS:
    joint = model.joint(name)  # KeyError if the MJCF lacks it
    assert model.jnt_type[joint.id] == mujoco.mjtJoint.mjJNT_HINGE, name
    act = model.actuator(name)
    assert model.actuator_trnid[act.id, 0] == joint.id, name
    # A velocity servo: the bias feeds back the joint velocity, not position.
    assert model.actuator_biasprm[act.id, 1] == 0, name
    assert model.actuator_biasprm[act.id, 2] < 0, name
