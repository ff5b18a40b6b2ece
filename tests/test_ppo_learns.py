"""PPO (quadchair.ppo.Trainer, the trainer the stair env uses) learns.

A task small enough to train in seconds on 2 cores, with the stair env's
interface (dict observations for actor and critic, auto-reset, truncation):
a point mass on a plane must reach a goal drawn anew each episode. The
policy starts at random; after a short training its deterministic return
must beat the untrained one's by far more than episode-to-episode noise.
"""

from brax.envs.base import State
import jax
import jax.numpy as jp
import ml_collections
import numpy as np
import pytest

from quadchair import ppo

HORIZON = 40  # steps per episode
DT = 0.1  # s


class Reach:
  """Point mass, velocity commands in [-1, 1]^2, goal 1 m away."""

  action_size = 2
  observation_size = {"state": (4,), "privileged_state": (4,)}

  def _obs(self, pos, goal):
    x = jp.concatenate([pos, goal - pos])
    return {"state": x, "privileged_state": x}

  def _new(self, rng):
    angle = jax.random.uniform(rng, (), minval=-jp.pi, maxval=jp.pi)
    return jp.zeros(2), jp.array([jp.cos(angle), jp.sin(angle)])

  def reset(self, rng):
    rng, k = jax.random.split(rng)
    pos, goal = self._new(k)
    info = {"rng": rng, "pos": pos, "goal": goal, "t": jp.zeros((), jp.int32),
            "truncation": jp.zeros(()), "time_out": jp.zeros(())}
    metrics = {"episode/done": jp.zeros(()), "episode/return": jp.zeros(())}
    return State(pos, self._obs(pos, goal), jp.zeros(()), jp.zeros(()),
                 metrics, info)

  def step(self, state, action):
    info = state.info
    pos = info["pos"] + DT * jp.clip(action, -1.0, 1.0)
    dist = jp.linalg.norm(info["goal"] - pos)
    reward = -dist * DT
    t = info["t"] + 1
    done = t >= HORIZON
    rng, k = jax.random.split(info["rng"])
    new_pos, new_goal = self._new(k)
    pos_out = jp.where(done, new_pos, pos)
    goal_out = jp.where(done, new_goal, info["goal"])
    info = {"rng": rng, "pos": pos_out, "goal": goal_out,
            "t": jp.where(done, 0, t), "truncation": done.astype(jp.float32),
            "time_out": done.astype(jp.float32)}
    metrics = {"episode/done": done.astype(jp.float32),
               "episode/return": reward}
    return State(pos_out, self._obs(pos_out, goal_out), reward,
                 done.astype(jp.float32), metrics, info)


def _config():
  c = ppo.default_config()
  c.num_envs = 32
  c.batch_size = 32
  c.num_minibatches = 4
  c.unroll_length = 10
  c.num_updates_per_batch = 4
  c.learning_rate = 3e-3
  c.entropy_cost = 1e-3
  c.discounting = 0.95
  c.reward_scaling = 1.0
  c.init_noise_std = 0.5
  c.policy_hidden_layer_sizes = (32, 32)
  c.value_hidden_layer_sizes = (32, 32)
  return ml_collections.ConfigDict(c)


def _returns(env, trainer, train_state, episodes=64):
  """Deterministic-policy episode returns from fixed seeds."""
  policy = trainer.make_policy(ppo.policy_params(train_state),
                               deterministic=True)
  states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(99),
                                                episodes))

  def body(s, _):
    a, _ = policy(s.obs, jax.random.PRNGKey(0))
    s = jax.vmap(env.step)(s, a)
    return s, s.reward

  _, rewards = jax.jit(lambda s: jax.lax.scan(body, s, None,
                                              length=HORIZON))(states)
  return np.asarray(rewards).sum(axis=0)


@pytest.mark.slow
def test_trainer_learns_to_reach():
  env = Reach()
  trainer = ppo.Trainer(env, _config())
  run = trainer.init(seed=0)
  before = _returns(env, trainer, ppo.unreplicate(run.train))
  for _ in range(150):
    train, env_state, key, _ = trainer.iteration(run.train, run.env, run.key)
    run = ppo.Run(train, env_state, key)
  after = _returns(env, trainer, ppo.unreplicate(run.train))
  gain = after.mean() - before.mean()
  noise = np.sqrt(before.var() / len(before) + after.var() / len(after))
  # Standing still scores -4 (1 m away for 4 s); reaching at full speed in
  # 1 s scores about -0.5. The gain must dwarf its standard error.
  assert gain > 10 * noise, (before.mean(), after.mean(), noise)
  assert after.mean() > -2.0, after.mean()
