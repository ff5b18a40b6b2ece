"""Test-wide settings and the tiny training run several test files share."""

import importlib.util
import json
import os
import subprocess
import sys

import pytest

# Headless rendering; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

# A few PPO iterations of 4 envs on the smoke preset: seconds per iteration.
TINY = [
    "--config=smoke",
    "--no-progress",
    "--config.ppo.num_envs=4",
    "--config.ppo.batch_size=4",
    "--config.ppo.num_minibatches=2",
    "--config.ppo.unroll_length=8",
    "--config.ppo.num_updates_per_batch=1",
    "--config.ppo.policy_hidden_layer_sizes=(16,)",
    "--config.ppo.value_hidden_layer_sizes=(16,)",
    "--config.env.lidar.num_azimuth=2",
    "--config.train.tensorboard=false",
]
PER_ITER = 4 * 2 * 8  # env steps per iteration: batch * minibatches * unroll


def load_experiment(name: str):
  """experiments/NAME.py imported as a module (the scripts are no package).

  NAME is the script's path under experiments/ without `.py`: "ship" and
  "trips" for the tools, "STUDY/SCRIPT" for a study's script, e.g.
  "learnability/learnability". The module is named after the script.
  """
  from quadchair import constants  # pylint: disable=import-outside-toplevel

  path = constants.REPO_ROOT / "experiments" / f"{name}.py"
  if not path.is_file():
    raise FileNotFoundError(f"no experiment script {path}")
  spec = importlib.util.spec_from_file_location(path.stem, path)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


@pytest.fixture(scope="session")
def cache_env(tmp_path_factory):
  """Environment for training subprocesses: a shared JAX compilation cache."""
  env = dict(os.environ)
  env.update({
      "JAX_COMPILATION_CACHE_DIR": str(tmp_path_factory.mktemp("jaxcache")),
      "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
      "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "-1",
      "PYTHONUNBUFFERED": "1",
  })
  return env


def train_tiny(env, workdir, *extra, check=True, timeout=900):
  """Runs `python -m quadchair.train` on the tiny config, as a user would."""
  cmd = [sys.executable, "-m", "quadchair.train", *TINY,
         f"--workdir={workdir}", *extra]
  proc = subprocess.run(cmd, env=env, capture_output=True, text=True,
                        timeout=timeout, check=False)
  if check and proc.returncode != 0:
    raise AssertionError(f"{cmd} failed:\n{proc.stdout}\n{proc.stderr}")
  return proc


@pytest.fixture(scope="session")
def straight(cache_env, tmp_path_factory):
  """An uninterrupted tiny run of 4 iterations, checkpointing every 2."""
  work = tmp_path_factory.mktemp("straight")
  train_tiny(cache_env, work, f"--config.ppo.num_timesteps={4 * PER_ITER}",
             f"--config.train.checkpoint_every_steps={2 * PER_ITER}")
  return work


def tiny_config():
  """The smoke preset with 2 LiDAR azimuths, 4 s episodes, tiny networks."""
  from quadchair import config as config_lib  # pylint: disable=import-outside-toplevel

  cfg = config_lib.load_preset("smoke")
  cfg.env.lidar.num_azimuth = 2
  cfg.env.episode_length_s = 4.0
  cfg.env.curriculum.distance_max = 1.0
  cfg.ppo.policy_hidden_layer_sizes = (16,)
  cfg.ppo.value_hidden_layer_sizes = (16,)
  return cfg


def export_zero_policy(cfg, out):
  """Exports a policy for `cfg` whose deterministic action is exactly 0.

  The open-loop TG as a policy: what the evaluator and the trip score is
  then the physics and the control code, nothing learnt.
  """
  # pylint: disable=import-outside-toplevel
  from brax.training.acme import running_statistics
  import jax
  import jax.numpy as jp

  from quadchair import checkpoint
  from quadchair import env as env_lib
  from quadchair import ppo

  env = env_lib.StairEnv(cfg.env)
  sizes = env.observation_size
  nets = ppo.make_networks(cfg.ppo, sizes, env.action_size)
  spec = {k: jax.ShapeDtypeStruct(v[-1:], jp.float32) for k, v in sizes.items()}
  policy = jax.tree_util.tree_map(
      jp.zeros_like, nets.policy_network.init(jax.random.PRNGKey(0)))
  params = (running_statistics.init_state(spec), policy,
            nets.value_network.init(jax.random.PRNGKey(1)))
  meta = {"config": cfg.to_dict(), "task": cfg.env.task,
          "observation_size": {k: list(v) for k, v in sizes.items()},
          "action_size": env.action_size, "device_count": 1, "env_steps": 0}
  checkpoint.export_policy(out, params, meta)
  return out


def strict_json(text):
  """json.loads that refuses the NaN and Infinity tokens (not JSON)."""
  def refuse(token):
    raise ValueError(f"{token} is not JSON")

  return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="session")
def zero_policy(tmp_path_factory):
  """A zero policy of tiny_config(), exported once per session.

  Shared read-only: a test that damages or replaces it works on a copy.
  (test_trip overrides it with a full-size ascent policy.)
  """
  return export_zero_policy(tiny_config(),
                            tmp_path_factory.mktemp("zero") / "policy")
