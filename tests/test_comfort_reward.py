"""The comfort shaping term (issue 18), small and on the CPU.

The term is the square of the seat's Wk-weighted vertical acceleration as
the env estimates it per decision (rewards.seat_vertical_acc through
comfort.wk_filter_step). Here: its signal on synthetic seat motion, then the
env's wiring in the C MuJoCo backend against CpuSim.
"""

import math

import jax
import jax.numpy as jp
import numpy as np
import pytest

from quadchair import comfort
from quadchair import cpu_sim
from quadchair import curriculum
from quadchair import env as env_lib
from quadchair import rewards

DT = 0.02  # s, the env's decision period
UP = np.array([0.0, 0.0, 1.0], np.float32)


def _terms(pos, up=UP, dt=DT):
  """The comfort term ((m/s^2)^2) per decision of seat positions (n, 3) m,
  wired as the env wires it."""
  zero = jp.zeros(())

  def step(carry, p):
    hist, wk, k = carry
    acc = rewards.seat_vertical_acc(p, hist, jp.asarray(up), dt, k > 2)
    wk, aw = comfort.wk_filter_step(wk, acc, dt)
    term = rewards.shaping_terms(zero, zero, zero, zero, zero,
                                 jp.zeros((4, 3)), jp.zeros(4, bool), zero,
                                 False, aw)["comfort"]
    return (jp.stack([p, hist[0]]), wk, k + 1), term

  init = (jp.zeros((2, 3)), comfort.wk_filter_init(), jp.ones((), jp.int32))
  _, terms = jax.lax.scan(step, init, jp.asarray(pos, jp.float32))
  return np.asarray(terms)


def _vertical_sine(f, acc_amp, seconds):
  """Seat positions (n, 3) m oscillating vertically at f Hz with an
  acceleration amplitude `acc_amp` m/s^2, sampled every DT."""
  t = np.arange(int(round(seconds / DT))) * DT
  z = 0.7 - acc_amp / (2 * math.pi * f)**2 * np.sin(2 * math.pi * f * t)
  return np.stack([np.zeros_like(t), np.zeros_like(t), z], axis=1)


def _expected_mean(f, acc_amp):
  """Mean square of the weighted sine: Wk times the second difference's
  sinc^2 (the seat_vertical_acc window)."""
  window = (math.sin(math.pi * f * DT) / (math.pi * f * DT))**2
  return 0.5 * (acc_amp * float(comfort.response("Wk", f)) * window)**2


def test_zero_for_a_seat_at_rest_or_at_constant_velocity():
  n = 500
  rest = np.tile([1.5, -0.2, 0.7], (n, 1))
  assert np.all(_terms(rest) == 0.0)
  t = np.arange(n)[:, None] * DT
  moving = np.array([-2.0, 0.1, 0.6]) + t * np.array([0.8, 0.1, 0.3])  # m/s
  tilted = np.array([math.sin(0.2), 0.0, math.cos(0.2)], np.float32)
  for up in (UP, tilted):
    terms = _terms(moving, up)
    assert np.all(np.isfinite(terms)) and terms.max() < 1e-4, terms.max()


@pytest.mark.parametrize("f", [4.0, 6.0, 8.0])
def test_mid_band_vibration_counts_more_than_slow_sway(f):
  """1 m/s^2 at 4-8 Hz (Wk near 1) against the same at 0.3 Hz (Wk 0.25)."""
  fast = _terms(_vertical_sine(f, 1.0, 20.0))
  slow = _terms(_vertical_sine(0.3, 1.0, 100.0))
  fast, slow = fast[len(fast) // 2:].mean(), slow[len(slow) // 2:].mean()
  assert fast == pytest.approx(_expected_mean(f, 1.0), rel=0.06)
  assert slow == pytest.approx(_expected_mean(0.3, 1.0), rel=0.1)
  assert fast > 10 * slow > 0


def test_bad_scales_fail_at_construction():
  c = env_lib.default_config()
  c.reward.scales.comfort = 0.5
  with pytest.raises(ValueError, match="use a value <= 0"):
    env_lib.check_config(c)
  c.reward.scales.comfort = -0.1
  c.ctrl_dt = 0.1  # 10 Hz: below the streaming Wk's 50 Hz
  with pytest.raises(ValueError, match="ctrl_dt <= 0.02"):
    env_lib.check_config(c)
  c.reward.scales.comfort = 0.0
  env_lib.check_config(c)  # without the term, any decision rate runs


# --------------------------------------------------------------------------
# In the env: C MuJoCo backend (compiles in seconds), against CpuSim
# --------------------------------------------------------------------------

EPISODE = 10  # decisions per episode (0.2 s)
SEEDS = (0, 1)
LEVEL = 3  # flat ground


@pytest.fixture(scope="module")
def env():
  c = env_lib.default_config("ascent")
  c.backend = "mujoco"
  c.mujoco_threads = 2
  c.lidar.num_azimuth = 2
  c.lidar.layers_deg = (0.0,)
  c.episode_length_s = EPISODE * c.ctrl_dt
  c.arrival.hold_s = 0.0  # success on entry: the episode is 0.2 s
  c.reward.scales.comfort = -1.0
  return env_lib.StairEnv(c)


@pytest.fixture(scope="module")
def rollout(env):
  """Zero-action States over an episode, its auto-reset and 4 decisions
  more, starting as CpuSim.reset(PRNGKey(seed), LEVEL) does."""
  cur = curriculum.State(jp.int32(LEVEL), jp.int32(0), jp.int32(0))

  keys = jax.vmap(jax.random.PRNGKey)(jp.asarray(SEEDS))
  states = [jax.jit(jax.vmap(lambda k: env.reset_at(k, cur)))(keys)]
  step = jax.jit(jax.vmap(env.step))
  zero = jp.zeros((len(SEEDS), env.action_size))
  for _ in range(EPISODE + 4):
    states.append(step(states[-1], zero))
  return states


def _aw(state, env):
  """|Wk-weighted seat acceleration| (m/s^2) from the logged term."""
  term = -np.asarray(state.metrics["reward/comfort"]) / env.config.ctrl_dt
  return np.sqrt(term)


def test_info_entries_ride_through_jit_vmap_and_reset(env, rollout):
  first, last = rollout[0], rollout[-1]
  for key, shape in (("seat_hist", (2, 3)), ("seat_wk", (3, 2))):
    for s in (first, last):
      assert s.info[key].shape == (len(SEEDS),) + shape
      assert s.info[key].dtype == jp.float32
  ended = rollout[EPISODE]
  assert np.all(np.asarray(ended.done) > 0)  # the time limit
  assert np.all(np.asarray(ended.info["step"]) == 0)
  assert np.all(np.asarray(ended.info["seat_wk"]) == 0)  # reset with it


def test_first_decisions_are_finite_without_a_spike(env, rollout):
  """Decisions 1-2 of each episode hold no two earlier seat positions: 0.
  A zero history would read ~|p| / dt^2 = 1700 m/s^2 instead."""
  aw = np.array([_aw(s, env) for s in rollout[1:]])  # (decisions, envs)
  assert np.all(np.isfinite(aw))
  for start in (0, EPISODE):  # the first episode and the auto-reset one
    assert np.all(aw[start:start + 2] == 0)
    assert np.all(aw[start + 2] > 0)
  assert aw.max() < 100.0, aw.max()


def test_equals_cpusim(env, rollout):
  """The env and CpuSim share finish_step: the same term, decision by
  decision, up to the float32 rounding of their separately jitted TG code
  (tests/test_physics.py), which the second difference divides by dt^2."""
  aw = np.array([_aw(s, env) for s in rollout[1:EPISODE + 1]])
  sim = cpu_sim.CpuSim(env.config, env=env)
  for i, seed in enumerate(SEEDS):
    sim.reset(jax.random.PRNGKey(seed), level=LEVEL)
    got = [abs(float(sim.step(np.zeros(env.action_size))[1]["seat_aw"]))
           for _ in range(EPISODE)]
    np.testing.assert_allclose(got, aw[:, i], rtol=1e-3, atol=2e-3)
