"""The C MuJoCo physics backend (env.backend = "mujoco"), small and on CPU.

Its physics must be MuJoCo's own, bit for bit; whole episodes of the
open-loop gait must end as they do in the evaluator's CpuSim; a blow-up stays
in its env and ends that episode as "diverged"; bad settings get one line.
"""

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

from quadchair import config as config_lib
from quadchair import cpu_sim
from quadchair import curriculum
from quadchair import env as env_lib
from quadchair import physics
from quadchair import sensors
from quadchair import train

N = 3


def small_config():
  c = env_lib.default_config("ascent")
  c.backend = "mujoco"
  c.mujoco_threads = 2
  c.lidar.num_azimuth = 4
  c.lidar.layers_deg = (0.0, 30.0)
  # The paper's entry rule (no hold, no fade): these comparisons of two
  # step loops end on entering the goal, short enough for the trot to keep
  # their float32 rounding at a few mm (a 1 s hold and the slow arrival
  # let it grow to ~0.1 m, the outcome still the same).
  c.arrival.hold_s = 0.0
  c.arrival.slow_radius = 0.0
  return c


@pytest.fixture(scope="module")
def env():
  return env_lib.StairEnv(small_config())


@pytest.fixture(scope="module")
def step(env):
  return jax.jit(jax.vmap(env.step))


def _starts(env, level, seeds):
  """Env States that begin exactly as CpuSim.reset(PRNGKey(seed), level)."""
  cur = curriculum.State(jp.int32(level), jp.int32(0), jp.int32(0))

  keys = jax.vmap(jax.random.PRNGKey)(jp.asarray(seeds))
  return jax.jit(jax.vmap(lambda k: env.reset_at(k, cur)))(keys)


def _mj_data(env, qpos, mocap, ctrl):
  """An MjData set up as CpuSim.reset does, on the backend's model."""
  m = env.physics.mj_model
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, 0)
  d.qpos[:] = qpos
  d.qvel[:] = 0.0
  d.ctrl[:] = ctrl
  d.mocap_pos[:] = mocap
  mujoco.mj_forward(m, d)
  return m, d


def test_step_is_mj_step_bit_for_bit(env):
  """Reset + two steps of random ctrl through the callback equal a plain
  MjData loop exactly: state, kinematics, toe forces and LiDAR."""
  p = env.physics
  keys = jax.random.split(jax.random.PRNGKey(3), N)
  flight = env.arena.fixed(0.12)
  qpos = jax.vmap(lambda k: env.start_qpos(k, flight))(keys)
  batch = lambda x: jp.broadcast_to(x, (N,) + jp.shape(x))
  mocap = batch(env.arena.mocap_pos(flight, 1))
  home = batch(jp.asarray(env._home_ctrl, jp.float32))  # pylint: disable=protected-access
  mass = jp.full((N,), 35.0)
  data = jax.jit(jax.vmap(p.reset))(qpos, home, mocap, mass)
  noise = jax.random.normal(jax.random.PRNGKey(4), (2, N, env.mj_model.nu))
  ctrls = home + 0.05 * noise
  run = jax.jit(jax.vmap(lambda d, u: p.step(d, u, 35.0, 2, sense=True)))
  for k in range(2):
    data = run(data, ctrls[k])
  for i in range(N):
    m = env.physics.mj_model
    scale = 35.0 / float(m.body_mass[env.ids.passenger])  # as CpuSim does
    m.body_mass[env.ids.passenger] = 35.0
    m.body_inertia[env.ids.passenger] *= scale
    _, d = _mj_data(env, np.asarray(qpos[i]), np.asarray(mocap[i]),
                    np.asarray(home[i]))
    for k in range(2):
      d.ctrl[:] = np.asarray(ctrls[k, i], np.float64)
      mujoco.mj_step(m, d)
      mujoco.mj_step(m, d)
    packed = np.asarray(data.state[i]).view(np.float64)
    want = np.concatenate([np.atleast_1d(getattr(d, f)).ravel()
                           for f in physics.STATE_FIELDS])
    np.testing.assert_array_equal(packed, want)
    np.testing.assert_array_equal(np.asarray(data.xpos[i]), np.float32(d.xpos))
    np.testing.assert_array_equal(np.asarray(data.geom_xmat[i]),
                                  np.float32(d.geom_xmat).reshape(-1, 3, 3))
    r = sensors.from_mujoco(m, d, env.ids, env.config.lidar)
    np.testing.assert_array_equal(np.asarray(data.toe_force[i]),
                                  np.float32(r.toe_force))
    np.testing.assert_array_equal(np.asarray(data.lidar[i]),
                                  np.float32(r.lidar))
    m.body_mass[:] = env.mj_model.body_mass  # undo, for the other tests
    m.body_inertia[:] = env.mj_model.body_inertia
  # Standing on its feet: the toes carry the robot (and are not all zero).
  assert float(np.sum(np.asarray(data.toe_force)[..., 2])) > 100 * N


def test_jit_vmap_scan_and_equal_seeds_give_equal_bits(env):
  keys = jax.random.split(jax.random.PRNGKey(0), N)
  state = jax.jit(jax.vmap(env.reset))(keys)
  act = 0.3 * jax.random.normal(jax.random.PRNGKey(1), (10, N, env.action_size))

  @jax.jit
  def rollout(s):
    return jax.lax.scan(lambda s, a: (jax.vmap(env.step)(s, a), None), s, act)[0]

  a, b = rollout(state), rollout(state)
  for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
  moved = (np.asarray(a.pipeline_state.qpos)
           - np.asarray(state.pipeline_state.qpos))
  assert np.abs(moved).max() > 1e-3  # it did simulate


def test_whole_open_loop_episodes_end_as_in_cpusim(env, step):
  """Level 3 (3 m on flat ground): the same outcome at the same decision
  (+-1). The physics calls are bit-identical (above); the jitted TG/IK code
  differs from CpuSim's separately jitted calls by float32 rounding (1 ulp
  in the TG phase), which the trot's contacts amplify to a few mm."""
  seeds, level = (0, 1), 3
  state = _starts(env, level, seeds)
  zero = jp.zeros((len(seeds), env.action_size))
  q, done, success = [], [], []
  for _ in range(env.episode_steps):
    state = step(state, zero)
    q.append(np.asarray(state.pipeline_state.qpos))
    done.append(np.asarray(state.done) > 0)
    success.append(np.asarray(state.metrics["episode/success"]) > 0)
    if np.all(np.any(done, axis=0)):
      break
  q, done, success = np.array(q), np.array(done), np.array(success)
  sim = cpu_sim.CpuSim(env.config, env=env)
  for i, seed in enumerate(seeds):
    sim.reset(jax.random.PRNGKey(seed), level=level)
    end = int(np.argmax(done[:, i]))
    err = 0.0
    for t in range(end + 2):
      _, out, _ = sim.step(np.zeros(env.action_size))
      if bool(out["done"]):
        break
      err = max(err, float(np.abs(np.float32(sim.data.qpos) - q[t, i]).max()))
    assert bool(out["done"]) and abs(t - end) <= 1
    assert bool(out["success"]) == bool(success[end, i])
    assert err < 0.03, err  # m / rad


def test_nan_stays_in_its_env_and_ends_it_as_diverged(env, step):
  state = _starts(env, 3, (0, 1, 2))
  bits = np.array(state.pipeline_state.state)
  packed = bits.view(np.float64)
  qvel_at = 1 + env.mj_model.nq  # STATE_FIELDS: time, qpos, qvel, ...
  packed[1, qvel_at + 2] = np.nan
  state = state.replace(
      pipeline_state=state.pipeline_state._replace(state=jp.asarray(bits)))
  out = step(state, jp.zeros((3, env.action_size)))
  diverged = np.asarray(out.metrics["episode/diverged"])
  assert diverged.tolist() == [0.0, 1.0, 0.0]
  assert np.asarray(out.done).tolist() == [0.0, 1.0, 0.0]
  c = env.config.reward
  assert float(out.reward[1]) == c.scales.fall * c.fall
  for leaf in jax.tree_util.tree_leaves(out.obs) + [out.pipeline_state.qpos]:
    assert np.all(np.isfinite(np.asarray(leaf)))  # env 1 was reset


def test_cpusim_reports_a_blow_up_instead_of_resetting(env):
  sim = cpu_sim.CpuSim(env.config, env=env)
  sim.reset(jax.random.PRNGKey(0), level=1)
  sim.data.qvel[2] = np.nan
  _, out, _ = sim.step(np.zeros(env.action_size))
  assert bool(out["diverged"]) and bool(out["done"]) and not bool(out["success"])


def test_bad_backend_and_threads_get_one_line():
  c = config_lib.load_preset("smoke")
  for key, value, words in (("env.backend", "mjxx", "unknown physics backend"),
                            ("env.mujoco_threads", "-1", "mujoco_threads")):
    bad = config_lib.apply_overrides(c, [(key, value)])
    with pytest.raises(config_lib.ConfigError, match=words):
      config_lib.validate(bad, 1)


def test_a_batch_that_cannot_fit_gets_one_line(tmp_path, capsys):
  n = 1 << 22
  rc = train.run([
      "--config=smoke", f"--workdir={tmp_path / 'w'}", "--no-progress",
      "--config.env.backend=mujoco", f"--config.ppo.num_envs={n}",
      f"--config.ppo.batch_size={n // 4}", "--config.ppo.num_minibatches=4",
  ])
  err = capsys.readouterr().err
  assert rc == 2 and "needs about" in err and "use at most" in err
  assert len(err.strip().splitlines()) == 1
  assert not list((tmp_path / "w").glob("checkpoints/*"))
