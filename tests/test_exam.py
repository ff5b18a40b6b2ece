"""Exams during training (quadchair/exam.py): the evaluator's settings on
the training backend, and each env's first episode scored."""

import pytest

from quadchair import config as config_lib
from quadchair import exam


def _smoke(goal: float):
  cfg = config_lib.load_preset("smoke")
  cfg.env.backend = "mujoco"
  cfg.env.episode_length_s = 1.5  # s: room for the 1 s arrival hold
  cfg.env.curriculum.distance_max = goal  # m
  cfg.ppo.num_envs = cfg.ppo.batch_size = 4
  cfg.ppo.num_minibatches = 2
  cfg.ppo.policy_hidden_layer_sizes = (16,)
  cfg.ppo.value_hidden_layer_sizes = (16,)
  return cfg


def _sit(cfg, episodes=4):
  """An exam of a fresh (untrained) policy."""
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  ex = exam.Exam(cfg, None, episodes)
  trainer = ppo.Trainer(ex.env, cfg.ppo)
  ex._make_policy = trainer.make_policy  # pylint: disable=protected-access
  params = ppo.policy_params(ppo.unreplicate(trainer.init(0).train))
  return ex(params, seed=0)


def test_the_exam_env_is_the_evaluators_on_the_training_backend():
  cfg = config_lib.load_preset("ascent")
  cfg.env.backend = "mjx"
  cfg.env.physics_model = "training"
  env = exam.env_config(cfg)
  assert env.backend == "mjx"
  assert env.physics_model == "full"
  assert env.termination.touch and not env.curriculum.enabled
  assert env.curriculum.top_riser_above == env.curriculum.top_mass_below == 0
  assert env.curriculum.kick_max == cfg.env.curriculum.kick_max
  assert env.curriculum.mass_max == cfg.env.curriculum.mass_max
  assert tuple(env.mix.stairs) == ()


@pytest.mark.slow
def test_an_exam_scores_each_envs_first_episode():
  # A goal under the chair: standing still for the arrival's hold succeeds.
  near = _sit(_smoke(goal=0.1))
  assert near["exam/success"] == 1.0 and near["exam/ended"] == 1.0
  assert near["exam/episodes"] == 4
  # A goal 2 m away in 1.5 s: an untrained policy cannot reach it, and every
  # episode has ended (at its time limit) when the exam is scored.
  far = _sit(_smoke(goal=2.0))
  assert far["exam/success"] == 0.0 and far["exam/ended"] == 1.0
