"""Exams during training: deterministic episodes at full difficulty.

The curriculum's top level holds a spread of risers and passengers, and its
training episodes run the stochastic policy with touches penalised instead
of ending them; so its success passes a threshold long after the policy
already climbs the paper's stair as the evaluator judges it (at 4096 envs
the descent scored 0.975 with the evaluator while its curriculum stood a
level below the top; experiments/scale/README.md). An exam plays
`train.exam_episodes` episodes on the training backend with the
evaluator's env config (`evaluate.env_config`: full difficulty, every touch
ends the episode, the full physics model) and the policy's mean action,
and scores each env's first episode. The trainer sits one every
`train.exam_every_steps` env steps once the curriculum's frontier reaches
`train.exam_from_frontier`, logs `exam/*`, and ends the run once an exam's
success is at least `train.stop_exam_success`. The checkpoint is then
judged by `quadchair.evaluate` (C MuJoCo) as before.
"""

import jax
import jax.numpy as jp
import ml_collections
import numpy as np

from quadchair import evaluate


def env_config(cfg) -> ml_collections.ConfigDict:
  """The evaluator's env config for a training config, on its backend."""
  env = evaluate.env_config({"config": cfg.to_dict()},
                            evaluate.Scenario(cfg.env.task))
  env.backend = cfg.env.backend
  return env


class Exam:
  """Plays and scores one exam (see the module docstring)."""

  def __init__(self, cfg, make_policy, episodes: int):
    """`cfg`: a training config; `make_policy`: the trainer's (or
    `ppo.make_inference_fn` of a checkpoint's networks)."""
    from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel

    self.env = env_lib.StairEnv(env_config(cfg))
    self.episodes = episodes
    self._make_policy = make_policy
    self._play = jax.jit(self._play_impl)

  def __call__(self, params, seed: int) -> dict[str, float]:
    """`exam/*` metrics of the policy `params` (normaliser, policy, value)."""
    won, fell, touched, ended = jax.device_get(
        self._play(params, jax.random.PRNGKey(seed)))
    return {"exam/success": float(np.mean(won)),
            "exam/falls": float(np.mean(fell)),
            "exam/touches": float(np.mean(touched)),
            "exam/ended": float(np.mean(ended)),
            "exam/episodes": float(self.episodes)}

  def _play_impl(self, params, key):
    policy = self._make_policy(params, deterministic=True)
    state = jax.vmap(self.env.reset)(jax.random.split(key, self.episodes))
    never = jp.zeros((self.episodes,), bool)

    def step(carry, _):
      state, won, fell, touched, ended = carry
      action, _ = policy(state.obs, key)
      state = jax.vmap(self.env.step)(state, action)
      first = (state.done > 0) & ~ended
      m = state.metrics
      won = won | (first & (m["episode/success"] > 0.5))
      fell = fell | (first & (m["episode/fall"] > 0.5))
      touched = touched | (first & (m["episode/touch"] > 0.5))
      return (state, won, fell, touched, ended | first), None

    # Every episode ends by its time limit, so one limit's steps score all.
    (_, won, fell, touched, ended), _ = jax.lax.scan(
        step, (state, never, never, never, never), None,
        length=self.env.episode_steps)
    return won, fell, touched, ended

