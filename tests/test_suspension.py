"""The seat suspension (quadchair.suspension) in C MuJoCo: it isolates, it
levels, and the env drives it."""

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

rig_accelerations = load_experiment("seat_suspension").rig_accelerations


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
                                        ("damping_ratio", -1.0)])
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
