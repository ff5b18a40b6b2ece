"""The seat suspension (quadchair.suspension) in C MuJoCo: it isolates, it
levels, and the env drives it."""

import copy
import math

import mujoco
import numpy as np
import pytest

from conftest import load_experiment

from quadchair import chair
from quadchair import constants
from quadchair import scene
from quadchair import suspension
from quadchair import variant

rig_accelerations = load_experiment(
    "seat_suspension/seat_suspension").rig_accelerations


@pytest.mark.parametrize("hz", [2.5, 5.0])
def test_the_spring_isolates_the_seat_from_its_mount(hz):
  mount, seat = rig_accelerations(True, hz)
  rigid_mount, rigid_seat = rig_accelerations(False, hz)
  assert rigid_seat == pytest.approx(rigid_mount, rel=0.05)  # bolted on
  # Transmissibility of a 0.5 Hz, 0.6-critical spring: 0.24 at 2.5 Hz,
  # 0.12 at 5 Hz.
  w = hz / 0.5
  zeta = suspension.default_config().damping_ratio
  expected = math.sqrt((1 + (2 * zeta * w) ** 2)
                       / ((1 - w * w) ** 2 + (2 * zeta * w) ** 2))
  assert seat / mount == pytest.approx(expected, rel=0.25)
  assert seat / mount < 0.3


@pytest.fixture(scope="module")
def sprung_config():
  c = chair.default_config()
  c.suspension.enabled = True
  return c


@pytest.fixture(scope="module")
def sprung_model(sprung_config):
  m, _ = scene.load("stairs", "ascent", sensors="toe",
                    suspension=sprung_config.suspension)
  return m


def test_the_model_gains_one_slide_and_keeps_its_keyframe(sprung_model):
  plain, _ = scene.load("stairs", "ascent", sensors="toe")
  m = sprung_model
  assert (m.nq, m.nv, m.nu) == (plain.nq + 1, plain.nv + 1, plain.nu + 1)
  slide = m.joint(suspension.JOINT)
  assert m.body(slide.bodyid[0]).name == constants.SEAT_BODY
  assert m.jnt_range[slide.id] == pytest.approx([-0.1, 0.1])
  # The seat starts one stroke higher (room to sink), the slide at 0.
  d0, d1 = mujoco.MjData(plain), mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(plain, d0, 0)
  mujoco.mj_resetDataKeyframe(m, d1, 0)
  mujoco.mj_kinematics(plain, d0)
  mujoco.mj_kinematics(m, d1)
  assert d1.qpos[slide.qposadr[0]] == 0.0
  site = constants.SEAT_SITE
  up = d1.xmat[m.body("chair_yaw").id].reshape(3, 3)[:, 2]
  assert d1.site(site).xpos == pytest.approx(
      d0.site(site).xpos + 0.1 * up, abs=1e-9)
  stiffness, _ = suspension.spring(suspension.default_config(), 65.0)
  assert m.jnt_stiffness[slide.id] == pytest.approx(stiffness, rel=0.01)


def test_a_longer_rebound_raises_the_travel_not_the_seat(sprung_model):
  c = chair.default_config().suspension
  c.enabled, c.rebound_stroke = True, 0.15
  m, _ = scene.load("stairs", "ascent", sensors="toe", suspension=c)
  slide = m.joint(suspension.JOINT)
  assert m.jnt_range[slide.id] == pytest.approx([-0.1, 0.15])
  seats = []
  for model in (sprung_model, m):
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    mujoco.mj_kinematics(model, d)
    seats.append(d.site(constants.SEAT_SITE).xpos.copy())
  assert seats[1] == pytest.approx(seats[0], abs=1e-9)


@pytest.mark.parametrize("pitch_deg, arm_deg", [(0, 0), (20, 15), (-8, 0),
                                                (30, 45)])
def test_the_levelling_force_uses_the_slides_own_axis(sprung_model,
                                                      pitch_deg, arm_deg):
  m = sprung_model
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  half = -math.radians(pitch_deg) / 2  # nose-up: a negative turn about y
  yaw = 0.3
  d.qpos[3:7] = [math.cos(half) * math.cos(yaw), -math.sin(half)
                 * math.sin(yaw), math.sin(half) * math.cos(yaw),
                 math.cos(half) * math.sin(yaw)]
  d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
  d.qpos[m.joint("chair_arm").qposadr[0]] = math.radians(arm_deg)
  mujoco.mj_kinematics(m, d)
  trunk = d.xmat[m.body(constants.ROOT_BODY).id].reshape(3, 3)
  slide_axis_z = d.xaxis[m.joint(suspension.JOINT).id][2]
  force = suspension.leveling_force(10.0, trunk, math.radians(arm_deg))
  assert float(force) == pytest.approx(10.0 * suspension.G * slide_axis_z,
                                       rel=1e-5)


@pytest.mark.parametrize("passenger_kg", [10.0, 57.0, 90.0])
def test_levelled_the_seat_rests_at_mid_stroke(sprung_model, passenger_kg):
  m = sprung_model
  ids = scene.Ids.resolve(m, scene.stairs.build(scene.spec_from("stairs")))
  body_mass, body_inertia = scene.passenger_inertia(m, ids, passenger_kg)
  saved = m.body_mass.copy(), m.body_inertia.copy()
  m.body_mass[:], m.body_inertia[:] = body_mass, body_inertia
  try:
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    structure = suspension.structure_mass(m, ids.seat_body, ids.passenger)
    adr = m.joint(suspension.JOINT).qposadr[0]
    for _ in range(400):  # 2 s standing in the keyframe's stance
      mujoco.mj_kinematics(m, d)
      trunk = d.xmat[ids.trunk].reshape(3, 3)
      arm = d.qpos[ids.chair_qpos[0]]
      d.ctrl[ids.suspension_act] = suspension.leveling_force(
          structure + passenger_kg, trunk, arm)
      mujoco.mj_step(m, d)
    assert abs(d.qpos[adr]) < 0.01  # m, within 1 cm of mid stroke
  finally:
    m.body_mass[:], m.body_inertia[:] = saved


def test_the_training_variant_keeps_the_tilt_beside_the_slide(sprung_config):
  held = variant.held_joints(sprung_config, False,
                             {n: 0.0 for n in constants.CHAIR_JOINTS})
  assert suspension.TILT_JOINT not in held
  model, layout = variant.load("stairs", "ascent", sprung_config)
  assert model.joint(suspension.JOINT).id >= 0
  assert model.joint(suspension.TILT_JOINT).id >= 0
  assert layout.ctrl.shape == (model.nu,)


@pytest.mark.parametrize("key, value", [("natural_hz", 0.0),
                                        ("stroke", -0.1),
                                        ("force_max", 0.0),
                                        ("damping_ratio", -1.0),
                                        ("rebound_stroke", -0.05)])
def test_bad_settings_name_the_key(key, value):
  c = chair.default_config()
  c.suspension[key] = value
  with pytest.raises(ValueError, match=f"chair.suspension.{key}"):
    chair.check(c)


def test_the_env_levels_the_seat_for_its_passenger():
  """CpuSim (the env's own control code in C MuJoCo): the levelling force
  carries the episode's passenger, and the policy's sizes do not change."""
  from conftest import tiny_config  # pylint: disable=import-outside-toplevel

  import jax  # pylint: disable=import-outside-toplevel

  from quadchair import cpu_sim  # pylint: disable=import-outside-toplevel

  cfg = tiny_config()
  plain = cpu_sim.CpuSim(cfg.env)
  cfg.env.chair.suspension.enabled = True
  sim = cpu_sim.CpuSim(cfg.env)
  assert sim.env.observation_size == plain.env.observation_size
  assert sim.env.action_size == plain.env.action_size
  m, ids = sim.model, sim.env.ids
  adr = m.joint(suspension.JOINT).qposadr[0]
  for passenger_kg in (10.0, 57.0):
    sim.reset(jax.random.PRNGKey(0), overrides={"mass": passenger_kg})
    for _ in range(25):  # 0.5 s, the gait ramping in
      sim.step(np.zeros(sim.env.action_size))
    d = sim.data
    sprung = suspension.structure_mass(m, ids.seat_body, ids.passenger)
    axis_z = d.xaxis[m.joint(suspension.JOINT).id][2]
    assert d.ctrl[ids.suspension_act] == pytest.approx(
        (sprung + passenger_kg) * suspension.G * axis_z, rel=0.02)
    assert abs(d.qpos[adr]) < 0.05  # m, the seat near mid stroke


def test_c_mujoco_loops_level_the_seat_as_the_env_does(sprung_model):
  m = sprung_model
  ids = scene.Ids.resolve(m, scene.stairs.build(scene.spec_from("stairs")))
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  d.qpos[m.joint("chair_arm").qposadr[0]] = 0.3
  mujoco.mj_kinematics(m, d)
  structure = suspension.structure_mass(m, ids.seat_body, ids.passenger)
  suspension.set_leveling(m, d, ids, structure)
  expected = suspension.leveling_force(
      structure + m.body_mass[ids.passenger],
      d.xmat[ids.trunk].reshape(3, 3), 0.3)
  assert d.ctrl[ids.suspension_act] == pytest.approx(float(expected))
  plain, built = scene.load("stairs", "ascent", sensors="toe")
  plain_ids = scene.Ids.resolve(plain, built)
  assert plain_ids.suspension_act == -1
  plain_data = mujoco.MjData(plain)
  suspension.set_leveling(plain, plain_data, plain_ids, structure)  # no-op
  assert not plain_data.ctrl.any()


def test_the_wheeled_posture_fits_the_sprung_model(sprung_model):
  """The trip's wheeled start (wheeled.wheel_qpos, the MJCF's 35 joints)
  is placed by joint name, the slide at mid stroke."""
  from quadchair import wheeled  # pylint: disable=import-outside-toplevel

  plain, _ = scene.load("stairs", "ascent", sensors="toe")
  geom = wheeled.WheelGeometry.from_model(plain)
  q = wheeled.wheel_qpos(geom, (0.3, 0.1), 0.2, True)
  np.testing.assert_array_equal(wheeled.to_model_qpos(plain, q), q)
  m = sprung_model
  out = wheeled.to_model_qpos(m, q)
  assert out.shape == (m.nq,)
  assert out[m.joint(suspension.JOINT).qposadr[0]] == 0.0
  for name in ("chair_yaw", "chair_slider", "FL_lower", "chair_seat_tilt"):
    assert out[m.joint(name).qposadr[0]] == q[
        plain.joint(name).qposadr[0]], name


@pytest.fixture(scope="module")
def horizontal_config():
  c = chair.default_config()
  c.suspension.enabled = True
  c.suspension.fore_aft_hz = 0.5
  c.suspension.lateral_hz = 0.8
  return c


@pytest.fixture(scope="module")
def horizontal_model(horizontal_config):
  m, _ = scene.load("stairs", "ascent", sensors="toe",
                    suspension=horizontal_config.suspension)
  return m


def _tilted(m, d, pitch_deg, roll_deg, yaw_deg=0.0):
  """The trunk turned (z-y-x: yaw, nose-up pitch, roll), kinematics done."""
  quat = np.zeros(4)
  rot = np.zeros(9)
  angles = np.radians([roll_deg, -pitch_deg, yaw_deg])
  mat = (_axis_mat(2, angles[2]) @ _axis_mat(1, angles[1])
         @ _axis_mat(0, angles[0]))
  rot[:] = mat.reshape(-1)
  mujoco.mju_mat2Quat(quat, rot)
  d.qpos[3:7] = quat
  mujoco.mj_kinematics(m, d)


def _axis_mat(axis, angle):
  c, s = math.cos(angle), math.sin(angle)
  i, j = [k for k in range(3) if k != axis]
  out = np.eye(3)
  out[i, i], out[i, j], out[j, i], out[j, j] = c, -s, s, c
  return out


def test_horizontal_slides_come_first_with_their_own_springs(
    horizontal_model, sprung_model, horizontal_config):
  m = horizontal_model
  base = sprung_model
  assert (m.nq, m.nv, m.nu) == (base.nq + 2, base.nv + 2, base.nu + 2)
  seat = m.body(constants.SEAT_BODY).id
  names = [m.joint(j).name for j in range(m.njnt)
           if m.jnt_bodyid[j] == seat]
  assert names == [*suspension.HORIZONTAL, suspension.JOINT,
                   suspension.TILT_JOINT]
  sprung = float(m.body_subtreemass[seat])
  for name, hz in zip(suspension.HORIZONTAL, (0.5, 0.8)):
    j = m.joint(name).id
    assert m.jnt_stiffness[j] == pytest.approx(
        sprung * (2 * math.pi * hz) ** 2, rel=1e-6)
    assert m.jnt_range[j] == pytest.approx([-0.08, 0.08])
    assert m.actuator(name).id >= 0
  # The keyframe still loads, every slide at its centre.
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  for name in (*suspension.HORIZONTAL, suspension.JOINT):
    assert d.qpos[m.joint(name).qposadr[0]] == 0.0
  one = horizontal_config.copy_and_resolve_references()
  one.suspension.lateral_hz = 0.0
  m1, _ = scene.load("stairs", "ascent", sensors="toe",
                     suspension=one.suspension)
  assert m1.nu == base.nu + 1
  assert mujoco.mj_name2id(m1, mujoco.mjtObj.mjOBJ_JOINT,
                           suspension.HORIZONTAL[1]) == -1


@pytest.mark.parametrize("pitch_deg, roll_deg, arm_deg, yaw_deg",
                         [(0, 0, 0, 0), (15, -7, 10, 0), (-20, 5, 0, 180),
                          (25, 10, 40, 90)])
def test_feedback_reads_the_slides_axes_as_mujoco_does(
    horizontal_model, pitch_deg, roll_deg, arm_deg, yaw_deg):
  m = horizontal_model
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  d.qpos[m.joint("chair_arm").qposadr[0]] = math.radians(arm_deg)
  d.qpos[m.joint("chair_yaw").qposadr[0]] = math.radians(yaw_deg)
  _tilted(m, d, pitch_deg, roll_deg, yaw_deg=30.0)
  plant = chair.plant(m, m.body(constants.SEAT_BODY).id)
  fb = chair.feedback(d, plant)
  want = np.stack([d.xaxis[m.joint(n).id] for n in suspension.HORIZONTAL],
                  axis=-1)
  np.testing.assert_allclose(fb.horizontal_axes, want, atol=1e-9)
  np.testing.assert_array_equal(fb.trunk_vel, d.qvel[:3])


def _settled(model, compensated=True):
  """The trunk held 0.3 m up, pitched 12 deg and rolled 8 deg, for 5 s:
  the data, the seat levelled and, where `compensated`, gravity's pull
  along its horizontal slides cancelled."""
  m = copy.deepcopy(model)
  # The trunk held still in the air: a huge armature on its free joint
  # (no free fall within a step, which would unload the seat).
  m.dof_armature[:6] = 1e9
  ids = scene.Ids.resolve(m, scene.stairs.build(scene.spec_from("stairs")))
  plant = chair.plant(m, ids.seat_body)
  structure = suspension.structure_mass(m, ids.seat_body, ids.passenger)
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  d.qpos[2] += 0.3  # clear of the floor
  _tilted(m, d, 12.0, 8.0)
  for _ in range(1000):  # 5 s
    fb = chair.feedback(d, plant)
    suspension.set_leveling(m, d, ids, structure,
                            fb.horizontal_axes if compensated
                            else np.zeros((3, 2)))
    mujoco.mj_step(m, d)
  return d


@pytest.mark.parametrize("compensated", [True, False])
def test_compensated_the_seat_stays_centred_on_a_tilted_chair(
    horizontal_model, compensated):
  """Gravity's pull along the slides, cancelled, leaves the seat at their
  centres; uncancelled it sags the seat by m g sin(tilt) / k (into the
  stops at 0.5 Hz)."""
  m = horizontal_model
  d = _settled(m, compensated)
  slides = [abs(d.qpos[m.joint(n).qposadr[0]]) for n in suspension.HORIZONTAL]
  assert abs(d.qpos[m.joint(suspension.JOINT).qposadr[0]]) < 0.01  # levelled
  if compensated:
    assert max(slides) < 0.005  # m
  else:
    assert min(slides) > 0.03  # m


@pytest.mark.parametrize("fore_aft, raised", [(0.0, 0.0), (-0.05, 0.0),
                                              (0.0, 0.06)])
def test_the_springs_rest_where_they_are_set(horizontal_config, fore_aft,
                                              raised):
  """`fore_aft_rest` and `rest_raise` move the fore-aft and vertical
  springs' rest places and the keyframe's seat with them, the stops
  staying; levelled and compensated on a tilted chair the seat settles
  there, the lateral slide at its centre."""
  c = horizontal_config.copy_and_resolve_references()
  c.suspension.fore_aft_rest = fore_aft
  c.suspension.rest_raise = raised
  chair.check(c)
  m, _ = scene.load("stairs", "ascent", sensors="toe",
                    suspension=c.suspension)
  x, y, z = (m.joint(n) for n in (*suspension.HORIZONTAL, suspension.JOINT))
  assert m.jnt_range[x.id] == pytest.approx([-0.08, 0.08])
  assert m.jnt_range[z.id] == pytest.approx([-0.1, 0.1])
  assert m.key_qpos[0, x.qposadr[0]] == pytest.approx(fore_aft)
  assert m.key_qpos[0, z.qposadr[0]] == pytest.approx(raised)
  d = _settled(m)
  assert d.qpos[x.qposadr[0]] == pytest.approx(fore_aft, abs=0.005)  # m
  assert d.qpos[z.qposadr[0]] == pytest.approx(raised, abs=0.01)  # m
  assert abs(d.qpos[y.qposadr[0]]) < 0.005  # m


@pytest.mark.parametrize("key, value, fore_aft_hz", [
    ("fore_aft_rest", -0.08, 0.5), ("fore_aft_rest", 0.1, 0.5),
    ("fore_aft_rest", -0.05, 0.0), ("rest_raise", -0.01, 0.0),
    ("rest_raise", 0.1, 0.0)])
def test_a_rest_place_needs_its_slide_and_room(key, value, fore_aft_hz):
  c = chair.default_config()
  c.suspension.fore_aft_hz = fore_aft_hz
  c.suspension[key] = value
  with pytest.raises(ValueError, match=f"chair.suspension.{key}"):
    chair.check(c)


def test_the_env_compensates_the_horizontal_slides():
  """CpuSim runs the env's own control: the slides' actuators carry the
  gravity pull along them and the chair's low-passed acceleration."""
  from conftest import tiny_config  # pylint: disable=import-outside-toplevel

  import jax  # pylint: disable=import-outside-toplevel

  from quadchair import cpu_sim  # pylint: disable=import-outside-toplevel

  cfg = tiny_config()
  sc = cfg.env.chair.suspension
  sc.enabled, sc.fore_aft_hz, sc.lateral_hz = True, 0.5, 0.5
  sc.horizontal_follow_hz = 0.5
  # The first level's goal lies within the arrival's slowing radius: no
  # fade, so the gait ramps in at full amplitude and tilts the chair.
  cfg.env.arrival.slow_radius = 0.0
  sim = cpu_sim.CpuSim(cfg.env)
  m, ids = sim.model, sim.env.ids
  sim.reset(jax.random.PRNGKey(0), overrides={"mass": 57.0})
  for _ in range(25):  # 0.5 s, the gait ramping in
    sim.step(np.zeros(sim.env.action_size))
  d = sim.data
  sprung = suspension.structure_mass(m, ids.seat_body, ids.passenger) + 57.0
  fb = chair.Feedback(*map(np.float32,
                           chair.feedback(d, sim.env.chair_plant)))
  ctrl, updates = sim.controller.control(
      sim.info, np.float32(d.xpos[ids.trunk]),
      np.float32(d.xmat[ids.trunk]).reshape(3, 3),
      np.zeros(sim.env.action_size, np.float32), fb)
  axes = np.stack([d.xaxis[m.joint(n).id] for n in suspension.HORIZONTAL],
                  axis=-1)
  assert np.abs(axes[2]).min() > 1e-3  # the gait tilts the chair
  acc_low = np.asarray(updates["chair_acc_low"])
  assert np.abs(acc_low).max() > 1e-3  # the gait ramping in
  np.testing.assert_allclose(
      np.asarray(ctrl)[ids.horizontal_act],
      sprung * (suspension.G * axes[2] + acc_low @ axes), rtol=1e-3,
      atol=1e-3)
  # The filter as specified: one step of the low-pass on the velocity's
  # finite difference.
  want = suspension.follow_step(cfg.env.chair.suspension, fb.trunk_vel,
                                sim.info["trunk_vel"],
                                sim.info["chair_acc_low"],
                                cfg.env.tg_dt, True, np)
  np.testing.assert_allclose(acc_low, want, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("follow_hz", [0.0, 0.5])
def test_the_feed_forward_keeps_the_seat_off_its_stops_when_speeding_up(
    horizontal_model, follow_hz):
  """The trunk driven forward at 1.5 m/s^2 for 3 s: on the 0.5 Hz spring
  alone the seat lags a / w^2 = 15 cm, onto its 8 cm stop; with the
  chair's low-passed acceleration carried it stays within 2 cm."""
  m = copy.deepcopy(horizontal_model)
  m.dof_armature[:6] = 1e9  # the trunk moves as driven (force / armature)
  ids = scene.Ids.resolve(m, scene.stairs.build(scene.spec_from("stairs")))
  plant = chair.plant(m, ids.seat_body)
  structure = suspension.structure_mass(m, ids.seat_body, ids.passenger)
  c = suspension.default_config()
  c.horizontal_follow_hz = follow_hz
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  d.qpos[2] += 0.3
  mujoco.mj_forward(m, d)
  dt = m.opt.timestep
  prev, acc_low = None, np.zeros(3)
  x = m.joint(suspension.HORIZONTAL[0]).qposadr[0]
  peak = 0.0
  d.qfrc_applied[0] = 1.5 * 1e9  # N: 1.5 m/s^2 forward
  for _ in range(600):
    fb = chair.feedback(d, plant)
    acc_low = suspension.follow_step(c, fb.trunk_vel, prev, acc_low, dt,
                                     prev is not None, np)
    prev = np.array(fb.trunk_vel)
    suspension.set_leveling(m, d, ids, structure, fb.horizontal_axes,
                            acc_low)
    mujoco.mj_step(m, d)
    peak = max(peak, abs(d.qpos[x]))
  if follow_hz:
    assert abs(d.qpos[x]) < 0.02 and peak < 0.06
  else:
    assert peak > 0.075


@pytest.mark.parametrize("key, value", [("fore_aft_hz", -0.5),
                                        ("lateral_hz", -1.0),
                                        ("horizontal_follow_hz", -0.5),
                                        ("horizontal_damping_ratio", -0.1),
                                        ("horizontal_stroke", 0.0)])
def test_bad_horizontal_settings_name_the_key(key, value):
  c = chair.default_config()
  c.suspension[key] = value
  with pytest.raises(ValueError, match=f"chair.suspension.{key}"):
    chair.check(c)
