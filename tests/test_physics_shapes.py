"""Shaped boxes: one model, a different staircase in each env, small, on CPU.

Env 0 of two turns a stair box by 30 deg, enlarges it 1.5x and moves it
beside the front-left wheel, which touches it 1.5 m from its centre: only
the enlarged box's bounds (radius, AABB) let MuJoCo's broad- and midphase
see that contact, and some LiDAR rays hit only the enlarged box. Each
backend must equal MuJoCo on a model edited the same way (C MuJoCo bit for
bit, MJX to float32 rounding) and env 1 the unedited model; without shaped
geoms nothing changes; bad settings get one line.
"""

import copy

import jax
import jax.numpy as jp
import mujoco
from mujoco import mjx
import numpy as np
import pytest

from quadchair import env as env_lib
from quadchair import physics
from quadchair import scene
from quadchair import sensors
from quadchair import variant

BOX = 0  # the stair box env 0 turns, enlarges and moves
YAW = np.radians(30.0)
SCALE = 1.5
PUSH = 0.005  # m, how far the enlarged box reaches into the wheel
MASS = 35.0  # kg, the passenger
NSTEP, NCALL = 2, 3  # substeps per step call, step calls


def lidar_cfg():
  c = sensors.lidar_config()
  c.num_azimuth = 8
  c.layers_deg = (0.0, 30.0)
  return c


def box_geoms(model, ids) -> np.ndarray:
  """The stair boxes' geoms, in `ids.box_mocap` order."""
  body = {int(model.body_mocapid[b]): b for b in range(model.nbody)}
  return np.array([model.body_geomadr[body[k]] for k in ids.box_mocap])


class Case:
  """Two envs' inputs (float32, as JAX passes them): env 0 shaped, env 1
  the keyframe's boxes."""

  def __init__(self, model, ids):
    self.geoms = box_geoms(model, ids)
    self.geom = int(self.geoms[BOX])
    self.mocap = int(ids.box_mocap[BOX])
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    mujoco.mj_forward(model, d)
    half0 = model.geom_size[self.geom]
    half = np.float32(half0 * SCALE)
    wheel_geom = ids.wheel_geoms[0]  # FL
    wheel, radius = d.geom_xpos[wheel_geom], model.geom_size[wheel_geom, 0]
    # The box's -y end face a PUSH into the wheel, the box reaching away
    # from the robot along its long (y) axis, its top above the wheel.
    axis_y = np.array([-np.sin(YAW), np.cos(YAW)])
    centre = wheel[:2] + (half[1] + radius - PUSH) * axis_y
    pos = np.array([*centre, wheel[2] + half[2] - 0.05])
    quat = np.array([np.cos(YAW / 2), 0.0, 0.0, np.sin(YAW / 2)])
    mocap_pos = np.float32(np.stack([d.mocap_pos] * 2))
    mocap_quat = np.float32(np.stack([d.mocap_quat] * 2))
    mocap_pos[0, self.mocap], mocap_quat[0, self.mocap] = pos, quat
    sizes = np.float32(np.stack([model.geom_size[self.geoms]] * 2))
    sizes[0, BOX] = half
    self.qpos = np.float32(np.stack([d.qpos] * 2))
    self.ctrl = np.float32(np.stack([model.key_ctrl[0]] * 2))
    self.mocap_pos, self.mocap_quat, self.sizes = mocap_pos, mocap_quat, sizes
    self.half = np.float64(half)


def compiled_box(spec_name: str, half: np.ndarray) -> mujoco.MjModel:
  """The scene compiled by MuJoCo with geom `spec_name`'s half sizes."""
  spec, _ = scene.load_spec("stairs", "ascent")
  spec.geom(spec_name).size = half
  return spec.compile()


def edited(model, ids, case: Case, env: int, sized: bool = True):
  """(MjModel, MjData) of `case`'s env edited into a copy of `model`: the
  box's size and bounds as MuJoCo's compiler writes them (`sized`), its
  pose, the passenger's mass; kinematics and contacts computed."""
  m = copy.deepcopy(model)
  scene.set_passenger_mass(m, ids, MASS)
  if env == 0 and sized:
    g, name = case.geom, model.geom(case.geom).name
    ref = compiled_box(name, case.half)
    leaf = m.body_bvhadr[m.geom_bodyid[g]]
    m.geom_size[g], m.geom_rbound[g] = ref.geom_size[g], ref.geom_rbound[g]
    m.geom_aabb[g], m.bvh_aabb[leaf] = ref.geom_aabb[g], ref.bvh_aabb[leaf]
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  d.qpos[:] = case.qpos[env]
  d.qvel[:] = 0.0
  d.ctrl[:] = case.ctrl[env]
  d.mocap_pos[:] = case.mocap_pos[env]
  d.mocap_quat[:] = case.mocap_quat[env]
  mujoco.mj_forward(m, d)
  return m, d


def box_contacts(m, d, geom: int) -> list[tuple[str, str]]:
  """The (geom1, geom2) names of `d`'s contacts that involve `geom`."""
  return [(m.geom(c.geom1).name, m.geom(c.geom2).name)
          for c in d.contact[:d.ncon] if geom in (c.geom1, c.geom2)]


def state_of(d, fields) -> np.ndarray:
  """`d`'s `fields`, flat, as the C backend packs its state."""
  return np.concatenate(
      [np.atleast_1d(getattr(d, f)).ravel() for f in fields])


# ---------------------------------------------------------------------------
# C MuJoCo
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def c_scene():
  model, built = scene.load("stairs", "ascent", sensors="toe")
  return model, scene.Ids.resolve(model, built)


@pytest.fixture(scope="module")
def case(c_scene):
  return Case(*c_scene)


@pytest.fixture(scope="module")
def c_shaped(c_scene, case):
  model, ids = c_scene
  return physics.make("mujoco", model, ids, lidar_cfg(), nthread=2,
                      shaped_geoms=case.geoms)


def c_rollout(p, case, shaped: bool = True):
  """States (reset, then after each step call) of `p` on `case`; the
  shapes passed where `shaped`."""
  quats = {"mocap_quat": case.mocap_quat} if shaped else {}
  sizes = {"geom_size": case.sizes} if shaped else {}
  reset = jax.jit(jax.vmap(
      lambda q, u, mp, kq, ks: p.reset(q, u, mp, MASS, **kq, **ks)))
  step = jax.jit(jax.vmap(
      lambda d, u, ks: p.step(d, u, MASS, NSTEP, sense=True, **ks)))
  out = [reset(case.qpos, case.ctrl, case.mocap_pos, quats, sizes)]
  for _ in range(NCALL):
    out.append(step(out[-1], case.ctrl, sizes))
  return out


@pytest.fixture(scope="module")
def c_run(c_shaped, case):
  return c_rollout(c_shaped, case)


def test_c_box_bounds_are_what_mujocos_compiler_writes(c_shaped, c_run, case):
  """The sim's own size, radius, AABB and body bounding volume of the box
  equal a model compiled with that size; the other boxes' and env 1's are
  the model's."""
  del c_run  # ran the batch
  b = c_shaped._host._batches[2]  # pylint: disable=protected-access
  model, g = c_shaped.mj_model, case.geom
  ref = compiled_box(model.geom(g).name, case.half)
  leaf = model.body_bvhadr[model.geom_bodyid[g]]
  assert ref.geom_rbound[g] > 1.4 * model.geom_rbound[g]
  fields = ("geom_size", "geom_rbound", "geom_aabb")
  for env, want in ((0, ref), (1, model)):
    got = b.get_model(env)
    for f in fields:
      np.testing.assert_array_equal(getattr(got, f)[g], getattr(want, f)[g])
      np.testing.assert_array_equal(np.delete(getattr(got, f), g, axis=0),
                                    np.delete(getattr(model, f), g, axis=0))
    np.testing.assert_array_equal(got.bvh_aabb[leaf], want.bvh_aabb[leaf])


def test_c_shaped_env_is_the_edited_model_bit_for_bit(c_scene, c_shaped,
                                                      c_run, case):
  """Reset and 3 x 2 substeps: state, kinematics and LiDAR equal mj_step
  on the edited model (env 0) and on the model (env 1) exactly; the wheel
  touches the enlarged box only, and that contact moved the robot."""
  fields = physics.SHAPED_STATE_FIELDS
  model, ids, cfg = c_shaped.mj_model, c_scene[1], lidar_cfg()
  for env in (0, 1):
    m, d = edited(model, ids, case, env)
    for k, data in enumerate(c_run):
      if k:
        for _ in range(NSTEP):
          mujoco.mj_step(m, d)
      packed = np.asarray(data.state[env]).view(np.float64)
      np.testing.assert_array_equal(packed, state_of(d, fields))
      np.testing.assert_array_equal(np.asarray(data.geom_xpos[env]),
                                    np.float32(d.geom_xpos))
      np.testing.assert_array_equal(
          np.asarray(data.lidar[env]),
          np.float32(sensors.from_mujoco(m, d, ids, cfg).lidar))
  m, d = edited(model, ids, case, 0)
  wheel = model.geom(ids.wheel_geoms[0]).name
  assert box_contacts(m, d, case.geom) == [(wheel, model.geom(case.geom).name)]
  far = [np.linalg.norm(c.pos - d.geom_xpos[case.geom])
         for c in d.contact[:d.ncon] if case.geom in (c.geom1, c.geom2)]
  assert min(far) > 1.4  # m: beyond the model's box radius (1.03) + wheel's
  m0, d0 = edited(model, ids, case, 0, sized=False)
  assert not box_contacts(m0, d0, case.geom)
  for _ in range(NCALL * NSTEP):
    mujoco.mj_step(m0, d0)
  moved = np.abs(np.asarray(c_run[-1].qpos[0]) - np.float32(d0.qpos)).max()
  assert moved > 1e-3  # m or rad


def test_c_a_new_batch_continues_the_carried_state(c_scene, c_run, case):
  """A fresh backend (as a resumed run has) steps on from the carried state
  exactly: the sizes come back at the step call, the quats in the state."""
  model, ids = c_scene
  p = physics.make("mujoco", model, ids, lidar_cfg(), nthread=2,
                   shaped_geoms=case.geoms)
  step = jax.jit(jax.vmap(lambda d, u, gs: p.step(
      d, u, MASS, NSTEP, sense=True, geom_size=gs)))
  data = step(c_run[0], case.ctrl, case.sizes)
  for x, y in zip(data, c_run[1]):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_c_lidar_sees_the_enlarged_box(c_scene, c_run, c_shaped, case):
  """Some rays stop on the enlarged box short of where the model's box lets
  them reach; none reads longer."""
  model, ids = c_shaped.mj_model, c_scene[1]
  m0, d0 = edited(model, ids, case, 0, sized=False)
  plain = np.float32(sensors.from_mujoco(m0, d0, ids, lidar_cfg()).lidar)
  closer = plain - np.asarray(c_run[0].lidar[0])
  assert closer.max() > 0.05 and closer.min() >= 0.0  # m


def test_c_without_shaped_geoms_is_as_before(c_scene, c_run, case):
  """shaped_geoms=(): today's state layout, and the same physics as the
  shaped backend given the model's boxes."""
  model, ids = c_scene
  p = physics.make("mujoco", model, ids, lidar_cfg(), nthread=2)
  m = p.mj_model
  nstate = 1 + m.nq + 2 * m.nv + m.na + 3 * m.nmocap
  host = p._host  # pylint: disable=protected-access
  assert host.fields == physics.STATE_FIELDS
  plain = c_rollout(p, case, shaped=False)
  assert plain[0].state.shape == (2, 2 * nstate)
  for a, b in zip(plain, c_run):  # env 1: the model's boxes
    np.testing.assert_array_equal(np.asarray(a.state[1]),
                                  np.asarray(b.state[1, :2 * nstate]))
    for x, y in zip(a[1:], b[1:]):
      np.testing.assert_array_equal(np.asarray(x[1]), np.asarray(y[1]))


# ---------------------------------------------------------------------------
# MJX
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mjx_scene():
  model, built = scene.load("stairs", "ascent", sensors="mjcf")
  return model, scene.Ids.resolve(model, built)


def mjx_reference(model, ids, case, env, sized=True):
  """(mjx.Model, mjx.Data) of `case`'s env on the edited model."""
  m, d = edited(model, ids, case, env, sized)
  m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
  return mjx.put_model(m, impl="jax"), mjx.put_data(m, d, impl="jax")


@pytest.mark.slow
def test_mjx_shaped_env_is_mjx_on_the_edited_model(mjx_scene):
  """Reset and 3 x 2 substeps of the vmapped backend against mjx.step on
  each env's edited model; LiDAR (both calls) sees the enlarged box."""
  model, ids = mjx_scene
  case = Case(model, ids)
  p = physics.make("mjx", model, ids, lidar_cfg(), shaped_geoms=case.geoms)

  def reset(q, u, mp, mq, gs):
    d = p.reset(q, u, mp, MASS, mocap_quat=mq, geom_size=gs)
    return d, p.lidar(d, geom_size=gs), p.readings(d, geom_size=gs).lidar

  def step(d, u, gs):
    return p.step(d, u, MASS, NSTEP, geom_size=gs)

  data, lidar, read = jax.jit(jax.vmap(reset))(
      case.qpos, case.ctrl, case.mocap_pos, case.mocap_quat, case.sizes)
  run, step = [data], jax.jit(jax.vmap(step))
  for _ in range(NCALL):
    run.append(step(run[-1], case.ctrl, case.sizes))
  ref_step = jax.jit(mjx.step)
  cfg = lidar_cfg()
  ref_lidar = jax.jit(lambda m, d: sensors.lidar_mjx(m, d, ids, cfg))
  for env in (0, 1):
    mx, dx = mjx_reference(model, ids, case, env)
    want = ref_lidar(mx, dx)
    np.testing.assert_allclose(lidar[env], want, atol=1e-4)
    np.testing.assert_allclose(read[env], want, atol=1e-4)
    for k, data in enumerate(run):
      if k:
        for _ in range(NSTEP):
          dx = ref_step(mx, dx)
      np.testing.assert_allclose(data.qpos[env], dx.qpos, atol=1e-4)
      np.testing.assert_allclose(data.qvel[env], dx.qvel, atol=1e-3)
  mx, dx = mjx_reference(model, ids, case, 0, sized=False)
  closer = ref_lidar(mx, dx) - lidar[0]
  assert float(closer.max()) > 0.05 and float(closer.min()) > -1e-4
  for _ in range(NCALL * NSTEP):
    dx = ref_step(mx, dx)
  assert float(jp.abs(run[-1].qpos[0] - dx.qpos).max()) > 1e-3


# ---------------------------------------------------------------------------
# Refusals
# ---------------------------------------------------------------------------


def _one_line(excinfo, *words):
  msg = str(excinfo.value)
  assert "\n" not in msg
  for w in words:
    assert w in msg


@pytest.mark.parametrize("backend", physics.BACKENDS)
def test_a_geom_that_is_no_box_gets_one_line(c_scene, backend):
  model, ids = c_scene
  toe = ids.toe_geoms[0]
  with pytest.raises(physics.PhysicsError) as e:
    physics.make(backend, model, ids, lidar_cfg(), shaped_geoms=[toe])
  _one_line(e, model.geom(toe).name, "only boxes")


@pytest.mark.parametrize("backend", physics.BACKENDS)
def test_shaped_geoms_on_the_training_variant_get_one_line(c_scene, backend):
  _, ids = c_scene  # the full model's, as the env's
  c = env_lib.default_config("ascent")
  model, layout = variant.load("stairs", "ascent", c.chair,
                               sensors="none" if backend == "mjx" else "toe")
  with pytest.raises(physics.PhysicsError) as e:
    physics.make(backend, model, ids, lidar_cfg(), layout=layout,
                 shaped_geoms=box_geoms(model, ids)[:1])
  _one_line(e, "physics_model=full")


def test_shapes_without_shaped_geoms_get_one_line(c_scene, case):
  model, ids = c_scene
  p = physics.make("mujoco", model, ids, lidar_cfg(), nthread=1)
  with pytest.raises(physics.PhysicsError) as e:
    p.reset(case.qpos[0], case.ctrl[0], case.mocap_pos[0], MASS,
            mocap_quat=case.mocap_quat[0])
  _one_line(e, "mocap_quat needs shaped_geoms")
  with pytest.raises(physics.PhysicsError) as e:
    p.reset(case.qpos[0], case.ctrl[0], case.mocap_pos[0], MASS,
            geom_size=case.sizes[0])
  _one_line(e, "geom_size has shape")
