"""The training CLI (issue 5): checkpoints, exact resume, SIGTERM, overrides.

Training runs go through `python -m quadchair.train` in subprocesses (as a
user runs it), with a shared JAX compilation cache so later runs skip most
of the compile time. The runs are tiny: a few PPO iterations of 4 envs.
"""

import json
import re
import signal
import subprocess
import sys
import time
import types

import jax
import numpy as np
import pytest

from conftest import PER_ITER
from conftest import TINY
from conftest import train_tiny

from quadchair import checkpoint
from quadchair import config as config_lib
from quadchair import train


# A stand-in for a local device where only the count matters.
CPU = types.SimpleNamespace(platform="cpu", device_kind="cpu")


def _policy_leaves(path):
  _, params, meta = checkpoint.load_policy(path)
  return jax.tree_util.tree_leaves(params), meta


@pytest.mark.slow
def test_tiny_run_trains_checkpoints_and_logs(straight):
  steps = sorted(int(p.name) for p in (straight / "checkpoints").iterdir()
                 if p.name.isdigit())
  assert steps == [2 * PER_ITER, 4 * PER_ITER]
  lines = [json.loads(l) for l in open(straight / "metrics.jsonl")]
  assert [l["env_steps"] for l in lines] == [PER_ITER * i for i in (1, 2, 3, 4)]
  for key in ("reward/lin_vel", "reward/goal", "episode/return",
              "curriculum/level", "curriculum/riser", "curriculum/mass",
              "curriculum/distance", "loss/policy_loss", "loss/entropy_loss",
              "time/sps", "time/wall"):
    assert key in lines[-1], key
  summary = json.loads((straight / "summary.json").read_text())
  assert summary["env_steps"] == 4 * PER_ITER and not summary["stopped_early"]


@pytest.mark.slow
def test_resume_matches_uninterrupted_run(straight, cache_env, tmp_path):
  train_tiny(cache_env, tmp_path, f"--config.ppo.num_timesteps={2 * PER_ITER}",
         f"--config.train.checkpoint_every_steps={2 * PER_ITER}")
  train_tiny(cache_env, tmp_path, "--resume",
         f"--config.ppo.num_timesteps={4 * PER_ITER}",
         f"--config.train.checkpoint_every_steps={2 * PER_ITER}")
  resumed, meta_r = _policy_leaves(tmp_path)
  direct, meta_d = _policy_leaves(straight)
  assert meta_r["env_steps"] == meta_d["env_steps"] == 4 * PER_ITER
  assert len(resumed) == len(direct) > 0
  for a, b in zip(resumed, direct):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.slow
def test_checkpoint_loads_for_inference(straight):
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  networks, params, meta = checkpoint.load_policy(straight)
  import ml_collections  # pylint: disable=import-outside-toplevel

  env = env_lib.StairEnv(ml_collections.ConfigDict(meta["config"]).env)
  obs = jax.jit(env.reset)(jax.random.PRNGKey(0)).obs
  policy = ppo.make_inference_fn(networks)(params, deterministic=True)
  action, _ = policy(obs, jax.random.PRNGKey(1))
  assert action.shape == (env.action_size,)
  assert np.all(np.isfinite(np.asarray(action)))


@pytest.mark.slow
def test_existing_workdir_is_never_overwritten(straight, cache_env):
  before = sorted(p.name for p in (straight / "checkpoints").iterdir())
  proc = train_tiny(cache_env, straight, check=False)
  assert proc.returncode == 2
  assert "already holds checkpoints" in proc.stderr
  assert sorted(p.name for p in (straight / "checkpoints").iterdir()) == before


@pytest.mark.slow
def test_resume_with_other_config_is_refused(straight, cache_env):
  proc = train_tiny(cache_env, straight, "--resume",
                "--config.ppo.learning_rate=0.5", check=False)
  assert proc.returncode == 2
  assert "config differs from the checkpoint's at ppo.learning_rate" in (
      proc.stderr
  )


def _resume_copy(straight, tmp_path, capsys):
  """Resumes a copy of `straight` in-process; returns (code, stderr)."""
  import shutil  # pylint: disable=import-outside-toplevel

  copy = shutil.copytree(straight, tmp_path / "copy")
  code = train.run([*TINY, f"--workdir={copy}", "--resume",
                    f"--config.ppo.num_timesteps={6 * PER_ITER}"])
  return code, capsys.readouterr().err.strip()


@pytest.mark.slow
def test_resume_with_another_observation_size_is_refused(straight, tmp_path,
                                                         capsys, monkeypatch):
  # The config is the same but the env's observation layout changed (as a
  # code change would): the checkpoint's recorded sizes no longer fit.
  real = checkpoint.read_meta

  def read_meta(mngr, step):
    meta = real(mngr, step)
    return {**meta, "observation_size": {**meta["observation_size"],
                                         "state": [999]}}

  monkeypatch.setattr(checkpoint, "read_meta", read_meta)
  code, err = _resume_copy(straight, tmp_path, capsys)
  assert code == 2 and "\n" not in err, err
  assert "--resume: checkpoint has observation sizes" in err and "999" in err


@pytest.mark.slow
def test_damaged_checkpoint_gives_a_clear_error(straight, tmp_path):
  import shutil  # pylint: disable=import-outside-toplevel

  copy = tmp_path / "damaged"
  shutil.copytree(straight, copy)
  step_dir = copy / "checkpoints" / str(4 * PER_ITER)
  for f in (step_dir / "policy").rglob("*"):
    if f.is_file():
      f.write_bytes(b"garbage")
  with pytest.raises(checkpoint.CheckpointError, match="cannot be restored"):
    checkpoint.load_policy(step_dir)
  with pytest.raises(checkpoint.CheckpointError, match="does not exist"):
    checkpoint.load_policy(tmp_path / "nowhere")


@pytest.mark.slow
def test_sigterm_writes_a_loadable_checkpoint(cache_env, tmp_path):
  cmd = [sys.executable, "-m", "quadchair.train", *TINY,
         f"--workdir={tmp_path}", "--config.ppo.num_timesteps=100000000",
         "--config.train.checkpoint_every_steps=100000000"]
  # Files, not pipes: XLA's cache-hit logging would fill an unread pipe.
  out_file = open(tmp_path / "stdout.txt", "w+", encoding="utf-8")
  err_file = open(tmp_path / "stderr.txt", "w+", encoding="utf-8")
  proc = subprocess.Popen(cmd, env=cache_env, stdout=out_file,
                          stderr=err_file, text=True)
  metrics = tmp_path / "metrics.jsonl"
  deadline = time.monotonic() + 600
  while time.monotonic() < deadline and proc.poll() is None:
    if metrics.is_file() and metrics.read_text().count("\n") >= 2:
      break
    time.sleep(1)
  assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()
  proc.send_signal(signal.SIGTERM)
  proc.wait(timeout=300)
  out_file.close()
  err_file.close()
  assert proc.returncode == 0, (tmp_path / "stderr.txt").read_text()
  summary = json.loads((tmp_path / "summary.json").read_text())
  assert summary["stopped_early"]
  leaves, meta = _policy_leaves(tmp_path)
  assert meta["env_steps"] == summary["env_steps"] >= 2 * PER_ITER
  assert leaves


@pytest.mark.slow
def test_two_host_devices(cache_env, tmp_path):
  env = {**cache_env,
         "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
  train_tiny(env, tmp_path, f"--config.ppo.num_timesteps={PER_ITER}")
  _, meta = _policy_leaves(tmp_path)
  assert meta["device_count"] == 2 and meta["env_steps"] == PER_ITER


@pytest.mark.slow
def test_resume_on_another_device_count_goes_on_on_fresh_envs(
    straight, cache_env, tmp_path):
  """2 devices where the checkpoint had 1: its env state does not split the
  same way, so the policy, optimiser and iteration go on with fresh envs."""
  import shutil  # pylint: disable=import-outside-toplevel

  copy = shutil.copytree(straight, tmp_path / "copy")
  env = {**cache_env,
         "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
  proc = train_tiny(env, copy, "--resume",
                    f"--config.ppo.num_timesteps={6 * PER_ITER}",
                    f"--config.train.checkpoint_every_steps={2 * PER_ITER}")
  assert "resuming the policy on fresh envs" in proc.stdout, proc.stdout
  _, meta = _policy_leaves(copy)
  assert meta["device_count"] == 2 and meta["env_steps"] == 6 * PER_ITER


@pytest.mark.slow
def test_resume_with_more_envs_keeps_levels_and_step_count(
    straight, cache_env, tmp_path):
  """A run resumed with twice the envs (a CPU run going on on a GPU) starts
  its envs at levels drawn from the saved ones and counts env steps on
  from the checkpoint's."""
  import shutil  # pylint: disable=import-outside-toplevel

  copy = shutil.copytree(straight, tmp_path / "copy")
  proc = train_tiny(cache_env, copy, "--resume", "--config.ppo.num_envs=8",
                    f"--config.ppo.num_timesteps={6 * PER_ITER}",
                    f"--config.train.checkpoint_every_steps={2 * PER_ITER}")
  assert "curriculum levels drawn from the saved 4 envs'" in proc.stdout
  lines = [json.loads(l) for l in open(copy / "metrics.jsonl")]
  assert [l["env_steps"] for l in lines][-2:] == [5 * PER_ITER, 6 * PER_ITER]
  _, meta = _policy_leaves(copy)
  assert meta["env_steps"] == 6 * PER_ITER


# The paper's entry rule (no hold, no fade): the tiny runs' episodes end
# as soon as a goal 0.5 m away is entered, so the table fills within a few
# iterations.
FRONTIER = ["--config.env.arrival.hold_s=0",
            "--config.env.arrival.slow_radius=0",
            "--config.env.curriculum.enabled=true",
            "--config.env.curriculum.mode=frontier",
            "--config.env.curriculum.distance_levels=2",
            "--config.env.curriculum.kick_levels=0",
            "--config.env.curriculum.distance_min=0.5",
            "--config.env.curriculum.distance_max=0.6",
            "--config.env.curriculum.min_episodes=1",
            "--config.env.curriculum.promote_rate=0.05",
            "--config.env.curriculum.demote_rate=0.0"]


@pytest.mark.slow
def test_frontier_run_logs_the_population_and_stops_once_learnt(cache_env,
                                                                tmp_path):
  """The frontier curriculum's metrics reach metrics.jsonl; a resume on
  more envs keeps its table; the stop rule ends the run before
  num_timesteps once the top level's training success holds, exports the
  policy and prints the command that evaluates it."""
  work = tmp_path / "frontier"
  train_tiny(cache_env, work, *FRONTIER,
             f"--config.ppo.num_timesteps={3 * PER_ITER}")
  lines = [json.loads(l) for l in open(work / "metrics.jsonl")]
  for key in ("curriculum/top_share", "curriculum/top_success",
              "curriculum/frontier", "curriculum/share_L0",
              "curriculum/success_L1"):
    assert key in lines[-1], key
  assert sum(lines[-1][f"curriculum/share_L{i}"] for i in (0, 1)) == (
      pytest.approx(1.0))
  episodes = [l["episode/count"] for l in lines]
  assert sum(episodes) > 0  # the table has something to keep

  proc = train_tiny(cache_env, work, *FRONTIER, "--resume",
                    "--config.ppo.num_envs=8",
                    "--config.train.stop_top_success=0.01",
                    "--config.train.stop_iterations=1",
                    f"--config.ppo.num_timesteps={60 * PER_ITER}")
  kept = re.search(r"level table kept \((\d+) recent episodes\)",
                   proc.stdout)
  assert kept and int(kept.group(1)) > 0, proc.stdout
  assert "task learnt" in proc.stdout, proc.stdout
  summary = json.loads((work / "summary.json").read_text())
  assert summary["env_steps"] < 60 * PER_ITER
  assert summary["learnt_at_env_steps"] == summary["env_steps"]
  assert (work / "policy" / "meta.json").is_file()
  assert f"python -m quadchair.evaluate {work / 'policy'}" in proc.stdout


@pytest.mark.slow
def test_an_exam_ends_the_run_once_the_task_is_learnt(cache_env, tmp_path):
  """With exams on, the trainer sits one after the first iteration, logs
  it, and stops once its success holds the threshold: a goal under the
  chair is learnt at once."""
  work = tmp_path / "exam"
  proc = train_tiny(cache_env, work,
                    "--config.env.curriculum.distance_max=0.1",
                    "--config.train.exam_every_steps=1",
                    "--config.train.exam_episodes=2",
                    "--config.train.stop_exam_success=0.5",
                    f"--config.ppo.num_timesteps={20 * PER_ITER}")
  assert "task learnt: exam success 1.000" in proc.stdout, proc.stdout
  lines = [json.loads(l) for l in open(work / "metrics.jsonl")]
  assert lines[-1]["exam/success"] == 1.0
  summary = json.loads((work / "summary.json").read_text())
  assert summary["env_steps"] == PER_ITER == summary["learnt_at_env_steps"]
  assert summary["exam_success"] == 1.0
  assert (work / "policy" / "meta.json").is_file()


def test_resampled_levels_come_from_the_saved_envs():
  from quadchair import curriculum  # pylint: disable=import-outside-toplevel

  saved = curriculum.State(np.array([[2, 5, 5, 7]], np.int32),
                           np.array([[1, 3, 0, 1]], np.int32),
                           np.array([[1, 2, 0, 1]], np.int32))
  got = train.resample_levels(saved, devices=2, per_device=64, seed=3)
  assert got.level.shape == (2, 64) and got.level.dtype == np.int32
  assert set(np.unique(got.level)) == {2, 5, 7}
  assert abs(np.mean(got.level == 5) - 0.5) < 0.15
  assert not got.history.any() and not got.count.any()


def test_a_table_kept_per_staircase_resumes_only_with_the_same_rows():
  env = config_lib.base_config("ascent").env
  env.mix.stairs = ("straight", "steep_20")
  env.curriculum.mode = "frontier"
  env.curriculum.by_stairs = True
  saved = env.to_dict()
  train._check_same_table(saved, env)  # the same rows: fine
  other = env.to_dict()
  other["mix"]["stairs"] = ("straight", "narrow")
  with pytest.raises(checkpoint.CheckpointError, match="by_stairs"):
    train._check_same_table(saved, other)
  one = env.to_dict()
  one["curriculum"]["by_stairs"] = False
  with pytest.raises(checkpoint.CheckpointError, match="one for all"):
    train._check_same_table(one, env)


# ----------------------------------------------------------------- config --


def test_bare_preset_and_dotted_overrides():
  args, overrides = train.parse_args(
      ["--config=ascent", "--config.ppo.num_timesteps=2e7",
       "--config.env.curriculum.enabled=false",
       "--config.env.lidar.layers_deg=(0.0,10.0)"]
  )
  cfg = config_lib.apply_overrides(config_lib.load_preset(args.config),
                                   overrides)
  assert cfg.ppo.num_timesteps == 20_000_000
  assert cfg.env.curriculum.enabled is False
  assert tuple(cfg.env.lidar.layers_deg) == (0.0, 10.0)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--config=acent"], "unknown preset 'acent'"),
        (["--config.ppo.num_envz=8"], "did you mean ppo.num_envs"),
        (["--config.ppo.num_envs=many"], "expected int"),
        (["--config.env.curriculum.enabled=maybe"], "expected bool"),
        (["--config.ppo.num_envs=3"], "not divisible by the 2 devices"),
        (["--config.ppo.num_envs=4096", "--config.ppo.batch_size=100",
          "--config.ppo.num_minibatches=3"], "must be a multiple"),
        (["--wokdir=x"], "unknown argument"),
        (["--work=x"], "unknown argument"),  # no abbreviations
        (["--config=missing.py"], "config file missing.py not found"),
        (["--config.env.curriculum.kick_max=nan"],
         "env.curriculum.kick_max=nan: must be a finite number"),
        (["--config.env.curriculum.mass_max=inf"],
         "env.curriculum.mass_max=inf: must be a finite number"),
        (["--config.env.lidar.layers_deg=(0.0,nan)"], "expected tuple"),
        # Staircases that cannot be built or walked (issue 30).
        (["--config.env.curriculum.kick_max=0.35",
          "--config.env.stairs.max_riser=0.4"], "above the legs' reach"),
        (["--config.env.stairs.tread=0.05"],
         "env.stairs: tread=0.05 m is shorter than a toe"),
        (["--config.env.stairs.kind=spiral",
          "--config.env.stairs.spiral_outer_radius=1.0"],
         "env.stairs: spiral annulus narrower than the robot"),
        (["--config.ppo.learning_rate=-1"],
         "ppo.learning_rate=-1.0: must be > 0"),
        (["--config.ppo.discounting=1.5"], "ppo.discounting=1.5: must be in"),
        (["--config.ppo.gae_lambda=nan"], "ppo.gae_lambda=nan"),
        (["--config.ppo.entropy_cost=-0.1"], "ppo.entropy_cost=-0.1"),
        (["--config.ppo.clipping_epsilon=0"], "ppo.clipping_epsilon=0.0"),
        (["--config.ppo.reward_scaling=0"], "ppo.reward_scaling=0.0"),
        (["--config.ppo.init_noise_std=-1"], "ppo.init_noise_std=-1.0"),
        (["--config.ppo.max_grad_norm=0"], "ppo.max_grad_norm=0.0"),
        # Layouts and curricula that cannot work.
        (["--config.ppo.num_envs=4096", "--config.ppo.batch_size=0",
          "--config.ppo.num_minibatches=3"], "use a divisor of 4096"),
        (["--config.ppo.num_envs=4", "--config.ppo.batch_size=0",
          "--config.ppo.num_minibatches=8"], "use a divisor of 4"),
        (["--config.ppo.learning_rate_schedule=adaptive"],
         "ppo.learning_rate_schedule='adaptive'"),
        (["--config.ppo.learning_rate_schedule=adaptive_kl",
          "--config.ppo.learning_rate=0.1"], "under the adaptive_kl schedule"),
        (["--config.env.curriculum.mode=frontier",
          "--config.env.curriculum.review_share=0.4",
          "--config.env.curriculum.ahead_share=0.6"],
         "leaves the frontier no resets"),
        (["--config.env.curriculum.min_episodes=500"],
         "curriculum.min_episodes=500"),
        (["--config.train.stop_top_success=1.5"],
         "train.stop_top_success=1.5"),
        (["--config.train.stop_exam_success=0.9"], "needs exams"),
        (["--config=ascent", "--config.env.curriculum.kick_levels=2"],
         "exams would never start"),
        (["--config.train.exam_every_steps=1000",
          "--config.train.exam_episodes=0"], "train.exam_episodes=0"),
    ],
)
def test_bad_input_is_one_line(argv, message, capsys, monkeypatch):
  monkeypatch.setattr(jax, "local_devices", lambda: [CPU, CPU])
  code = train.run(argv if argv[0].startswith("--config=")
                   else ["--config=smoke", *argv])
  err = capsys.readouterr().err.strip()
  assert code == 2
  assert message in err and "\n" not in err, err


def test_a_cpu_gets_c_mujoco_and_the_cpu_layout_unless_told_otherwise():
  cfg = config_lib.load_preset("ascent")
  cpu, changed = train.resolve_hardware(cfg, "cpu", set())
  assert cpu.env.backend == "mujoco"
  assert cpu.ppo.num_envs == cfg.cpu.num_envs != cfg.ppo.num_envs
  assert f"ppo.num_envs={cfg.cpu.num_envs}" in changed
  gpu, changed = train.resolve_hardware(cfg, "gpu", set())
  assert gpu.env.backend == "mjx" and gpu.ppo.num_envs == cfg.ppo.num_envs
  assert not changed
  # A flag on the command line wins over the CPU layout, and a forced
  # backend stays.
  told = config_lib.apply_overrides(cfg, [("ppo.batch_size", "64"),
                                          ("env.backend", "mjx")])
  mine, _ = train.resolve_hardware(told, "cpu", {"ppo.batch_size",
                                                 "env.backend"})
  assert mine.ppo.batch_size == 64 and mine.env.backend == "mjx"
  assert mine.ppo.num_updates_per_batch == cfg.cpu.num_updates_per_batch != (
      cfg.ppo.num_updates_per_batch)  # the fields not given follow the CPU
  # An env count on the command line asks for the preset's own (GPU)
  # layout at that size: one unroll per env, its minibatches and schedule.
  told = config_lib.apply_overrides(cfg, [("ppo.num_envs", "4096")])
  big, changed = train.resolve_hardware(told, "cpu", {"ppo.num_envs"})
  assert not changed and big.ppo.num_envs == 4096
  assert big.ppo.to_dict() == {**cfg.ppo.to_dict(), "num_envs": 4096}


def test_presets_and_models_load_from_any_working_directory(tmp_path,
                                                           monkeypatch):
  from quadchair import constants  # pylint: disable=import-outside-toplevel
  from quadchair import scene  # pylint: disable=import-outside-toplevel

  monkeypatch.chdir(tmp_path)
  root = constants.REPO_ROOT
  assert (root / "pyproject.toml").is_file()
  for path in (config_lib.PRESET_DIR, constants.ROBOT_XML):
    assert path.is_absolute() and path.is_relative_to(root), path
  assert config_lib.load_preset("smoke").name == "smoke"
  assert scene.load_model_file(constants.ROBOT_XML).nu == 28


def test_print_config_prints_the_resolved_config(capsys):
  code = train.run(["--config=smoke", "--config.ppo.num_envs=8",
                    "--print-config"])
  cfg = json.loads(capsys.readouterr().out)
  assert code == 0 and cfg["ppo"]["num_envs"] == 8 and cfg["name"] == "smoke"


def test_help_lists_every_preset(capsys):
  with pytest.raises(SystemExit) as e:
    train.parse_args(["--help"])
  out = " ".join(capsys.readouterr().out.split())
  assert e.value.code == 0
  for name in config_lib.presets():
    assert name in out, name
  assert len(config_lib.presets()) >= 5


def test_resume_accepts_new_fields_and_reward_weights(tmp_path, monkeypatch,
                                                     capsys):
  """A field the checkpoint's config predates, left at its default, is not
  a config change; a reward weight may change on resume (and is said);
  anything else still refuses (unit test of the resume check)."""
  cfg = config_lib.load_preset("smoke")
  saved = cfg.to_dict()
  del saved["env"]["reward"]["scales"]["comfort"]  # an older checkpoint
  meta = {"config": saved}

  class Mngr:
    def latest_step(self):
      return 64

  work = tmp_path / "w"
  (work / "checkpoints" / "64").mkdir(parents=True)
  monkeypatch.setattr(checkpoint, "manager", lambda *a, **k: Mngr())
  monkeypatch.setattr(checkpoint, "read_meta", lambda m, s: meta)
  open_workdir = train._open_workdir  # pylint: disable=protected-access
  _, step, got = open_workdir(work, cfg, resume=True)
  assert step == 64 and got is meta
  other = config_lib.apply_overrides(cfg, [("ppo.learning_rate", "0.5")])
  with pytest.raises(checkpoint.CheckpointError, match="learning_rate"):
    open_workdir(work, other, resume=True)
  newer = config_lib.apply_overrides(cfg, [("env.reward.scales.progress",
                                            "7.0")])
  open_workdir(work, newer, resume=True)
  said = capsys.readouterr().out
  assert "resume: env.reward.scales.progress 20.0 -> 7.0" in said
  calmer = config_lib.apply_overrides(cfg, [("ppo.entropy_cost", "0.0042")])
  open_workdir(work, calmer, resume=True)
  assert "resume: ppo.entropy_cost" in capsys.readouterr().out
  levelled = config_lib.apply_overrides(cfg, [("env.chair.tilt_leveling",
                                               "True")])
  open_workdir(work, levelled, resume=True)
  assert "resume: env.chair.tilt_leveling False -> True" in (
      capsys.readouterr().out)
  reclined = config_lib.apply_overrides(cfg, [("env.chair.recline", "0.1")])
  open_workdir(work, reclined, resume=True)
  assert "resume: env.chair.recline 0.0 -> 0.1" in capsys.readouterr().out
  shorter = config_lib.apply_overrides(cfg, [("env.chair.arm_max", "0.5")])
  with pytest.raises(checkpoint.CheckpointError, match="arm_max"):
    open_workdir(work, shorter, resume=True)


@pytest.mark.slow
def test_init_from_a_policy_starts_from_its_parameters(zero_policy, cache_env,
                                                       tmp_path):
  proc = train_tiny(cache_env, tmp_path / "ft", f"--init-from={zero_policy}",
                    f"--config.ppo.num_timesteps={PER_ITER}",
                    "--config.ppo.learning_rate=1e-6")
  assert f"initialised from {zero_policy}" in proc.stdout
  leaves, meta = _policy_leaves(tmp_path / "ft")
  zero, _ = _policy_leaves(zero_policy)
  # (normaliser, policy, value): the policy, all zeros in the export, moved
  # at most a few learning-rate steps; a fresh init is O(0.1).
  _, policy, _ = checkpoint.load_policy(tmp_path / "ft")[1]
  assert max(float(np.max(np.abs(x)))
             for x in jax.tree_util.tree_leaves(policy)) < 1e-3
  assert meta["init_from"] == {"path": str(zero_policy), "env_steps": 0}
  assert len(leaves) == len(zero)


def test_init_from_refuses_resume_and_other_networks(zero_policy, cache_env,
                                                     tmp_path):
  both = train_tiny(cache_env, tmp_path / "a", f"--init-from={zero_policy}",
                    "--resume", check=False)
  assert both.returncode == 2
  assert "give one" in both.stderr.strip().splitlines()[-1]
  wider = train_tiny(cache_env, tmp_path / "b", f"--init-from={zero_policy}",
                     "--config.ppo.policy_hidden_layer_sizes=(8,)",
                     check=False)
  assert wider.returncode == 2
  assert "networks differ" in wider.stderr.strip().splitlines()[-1]
