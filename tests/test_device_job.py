"""The one-call device job (experiments/device/job.sh), run on the CPU.

Tiny config, one task: the job trains, exports, evaluates and packs what a
fresh machine needs; a second call, fed only the pack, resumes it.
"""

import json
import os
import pathlib
import shutil
import subprocess
import tarfile

import pytest

from quadchair import constants

JOB = constants.REPO_ROOT / "experiments" / "device" / "job.sh"
TINY = [
    "--config.ppo.num_envs=4", "--config.ppo.batch_size=4",
    "--config.ppo.num_minibatches=2", "--config.ppo.unroll_length=8",
    "--config.ppo.policy_hidden_layer_sizes=(16,)",
    "--config.ppo.value_hidden_layer_sizes=(16,)",
    "--config.env.lidar.num_azimuth=2",
]
PER_ITER = 4 * 2 * 8


def _job(tmp, out, steps, cache_env, tasks="ascent", **extra):
  env = {**cache_env, "DEVICE_JOB_CPU": "1", "TASKS": tasks,
         "RUNS": str(tmp / "runs"), "CARRY": str(tmp / "carry"), **extra}
  out.mkdir(parents=True)
  proc = subprocess.run(
      ["bash", str(JOB), str(out), "600", "2", *TINY,
       f"--config.ppo.num_timesteps={steps}"],
      env=env, capture_output=True, text=True, timeout=1500, check=False)
  assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
  return proc.stdout


@pytest.mark.slow
def test_job_packs_what_a_fresh_machine_resumes(tmp_path, cache_env):
  first = tmp_path / "out1"
  log = _job(tmp_path, first, 2 * PER_ITER, cache_env)
  assert "packed" in log
  with tarfile.open(first / "ascent.tgz") as tar:
    names = tar.getnames()
  for want in ("ascent/metrics.jsonl", "ascent/eval.json",
               "ascent/policy/meta.json", "ascent/train_ascent.log"):
    assert want in names, want
  assert any(n.startswith(f"ascent/checkpoints/{2 * PER_ITER}/") for n in names)
  assert not any("/env/" in n for n in names)  # no env state: small
  for f in first.iterdir():
    assert f.stat().st_size < 16 * 2**20  # what the device tool brings back

  # A fresh machine: nothing but the pack (and the wheels) comes with it.
  shutil.rmtree(tmp_path / "runs")
  (tmp_path / "carry").mkdir()
  shutil.copy(first / "ascent.tgz", tmp_path / "carry")
  second = tmp_path / "out2"
  log = _job(tmp_path, second, 3 * PER_ITER, cache_env)
  with tarfile.open(second / "ascent.tgz") as tar:
    tar.extractall(tmp_path / "back", filter="data")
  run = tmp_path / "back" / "ascent"
  rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
  assert [r["env_steps"] for r in rows] == [PER_ITER * k for k in (1, 2, 3)]
  assert "resuming the policy on fresh envs" in (run / "train_ascent.log").read_text()
  report = json.loads((run / "eval.json").read_text())
  assert report["episodes"] == 2

  # A tagged run: the same task with its own overrides, resumed from the
  # task's pack under its own name.
  shutil.copy(second / "ascent.tgz", tmp_path / "carry")
  third = tmp_path / "out3"
  _job(tmp_path, third, 4 * PER_ITER, cache_env, tasks="ascent_b",
       EXTRA_b="--config.env.reward.scales.comfort=-0.5")
  with tarfile.open(third / "ascent_b.tgz") as tar:
    tar.extractall(tmp_path / "back_b", filter="data")
  run = tmp_path / "back_b" / "ascent_b"
  config = json.loads((run / "config.json").read_text())
  assert config["env"]["reward"]["scales"]["comfort"] == -0.5
  rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
  assert rows[-1]["env_steps"] == 4 * PER_ITER
  assert json.loads((run / "eval.json").read_text())["episodes"] == 2
