"""Batch work on an executor (issue 32): Ray gives the pool's numbers,
outlives a dying worker, and says in one line what is wrong with it."""

import argparse
import json
import math
import os
import pathlib
import shutil
import socket
import subprocess
import sys
import warnings

import pytest

from conftest import load_experiment
from conftest import strict_json
from quadchair import evaluate
from quadchair import executor
from quadchair import trip

# Flat, one second each: the zero policy's cheapest episodes.
SHORT = evaluate.Scenario("ascent", riser=0.0,
                          extra=(("episode_length_s", "1.0"),
                                 ("arrival.hold_s", "0.5")))
TIMING = ("wall_s", "throughput")  # the only fields allowed to differ
FIRST = 100  # SHORT's seeds here: FIRST .. FIRST + 3
DEATHS = {FIRST + 1: 1, FIRST + 2: 99}  # worker deaths per seed


def _need_ray():
  """The ray module. CI installs the ray extra; elsewhere a test that
  needs it is skipped without it."""
  if os.environ.get("CI") != "true":
    pytest.importorskip("ray")
  import ray  # pylint: disable=import-outside-toplevel

  return ray


@pytest.fixture(scope="module")
def ray_executor(tmp_path_factory):
  """2 actors on a real local Ray instance of 2 CPUs, shared by this
  module's tests (a worker costs seconds to start); their worker dies on
  DEATHS' seeds."""
  ray = _need_ray()

  with warnings.catch_warnings():  # Ray starts its processes by fork+exec
    warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING",
             log_to_driver=False,
             object_store_memory=executor.OBJECT_STORE_BYTES)
  marks = tmp_path_factory.mktemp("marks")
  with executor.RayExecutor(2, retries=1,
                            fault=executor.Fault(DEATHS, str(marks))) as ex:
    yield ex, marks
  ray.shutdown()


@pytest.fixture(scope="module")
def pool_rows(zero_policy):
  """SHORT's seeds FIRST.. FIRST + 3 on this machine, in this process."""
  return evaluate.run_episodes(zero_policy, SHORT, 4, 1, FIRST, False)


def _timeless(obj):
  """`obj` without timing fields, NaN as None (NaN != NaN)."""
  if isinstance(obj, dict):
    return {k: _timeless(v) for k, v in obj.items() if k not in TIMING}
  if isinstance(obj, list):
    return [_timeless(v) for v in obj]
  if isinstance(obj, float) and math.isnan(obj):
    return None
  return obj


class _Interrupts:
  """tqdm.tqdm stand-in: Ctrl-C on the `at`-th episode to finish."""

  finished = 0
  at = 0

  def __init__(self, **kwargs):
    del kwargs

  def update(self, n):
    _Interrupts.finished += n
    if _Interrupts.finished == _Interrupts.at:
      raise KeyboardInterrupt

  def close(self):
    pass


@pytest.mark.slow
def test_a_grid_on_ray_is_the_grid_on_the_pool_even_interrupted(
    zero_policy, tmp_path, monkeypatch, ray_executor):
  """Same cells, same table, bit for bit; a Ctrl-C in the second cell
  keeps the first, stops the episode in flight, and the grid resumes on
  the same workers."""
  import tqdm  # pylint: disable=import-outside-toplevel

  spec = {"checkpoint": str(zero_policy), "episodes": 2, "workers": 2,
          "axes": {"task": ["ascent"], "riser": [0.0, 0.12]}}
  pool = evaluate.run_grid({**spec, "workers": 1}, tmp_path / "pool",
                           progress=False)
  ex, _ = ray_executor
  monkeypatch.setattr(tqdm, "tqdm", _Interrupts)
  _Interrupts.finished, _Interrupts.at = 0, 3  # 2nd cell's 1st episode
  with pytest.raises(KeyboardInterrupt):
    evaluate.run_grid(spec, tmp_path / "ray", progress=False, executor=ex)
  kept = sorted(p.name for p in (tmp_path / "ray" / "cells").iterdir())
  assert kept == ["task=ascent,riser=0.0.json"]
  # The stopped episode's worker was killed and is awaited back: none is
  # left running the interrupted cell.
  assert len(ex._idle) + len(ex._pings) == 2  # pylint: disable=protected-access
  monkeypatch.undo()
  table = evaluate.run_grid(spec, tmp_path / "ray", progress=False,
                            executor=ex)
  assert table == pool
  for name in ("table.csv", "cells/task=ascent,riser=0.0.json",
               "cells/task=ascent,riser=0.12.json"):
    on_pool, on_ray = ((tmp_path / d / name).read_text()
                       for d in ("pool", "ray"))
    if name.endswith(".json"):
      on_pool, on_ray = (_timeless(strict_json(t)) for t in (on_pool, on_ray))
      assert len(on_ray["rows"]) == 2
    assert on_ray == on_pool, name


@pytest.mark.slow
def test_a_killed_worker_costs_only_its_episode_then_it_is_named(
    zero_policy, pool_rows, ray_executor):
  """Seed FIRST + 1's worker dies once: run again, same numbers. Seed
  FIRST + 2's dies every time: after one retry it is a failed episode,
  counted and named; the other seeds are untouched."""
  ex, marks = ray_executor
  rows, meta = evaluate.run_episodes(zero_policy, SHORT, 4, 2, FIRST, False,
                                     executor=ex)
  assert [len(list((marks / str(s)).iterdir())) for s in DEATHS] == [1, 2]
  lost = FIRST + 2
  want = [r for r in pool_rows[0] if r["seed"] != lost]
  assert _timeless(rows) == _timeless(want)
  report = evaluate.summarize(rows, SHORT, meta)
  assert report["episodes"] == 3 and lost not in report["seeds"]
  assert report["failed_episodes"] == 1
  [failure] = strict_json(evaluate.to_json(report))["failures"]
  assert failure["seed"] == lost and failure["attempts"] == 2
  assert "Actor" in failure["error"]
  assert ("FAILED episodes     1, not counted anywhere below (seeds"
          f" {lost}:") in evaluate.table(report)
  rest = {k: v for k, v in report.items()
          if k not in ("failed_episodes", "failures")}
  assert _timeless(rest) == _timeless(
      evaluate.summarize(want, SHORT, pool_rows[1]))


@pytest.mark.slow
def test_an_episodes_own_error_comes_back_as_the_pool_raises_it(
    zero_policy, ray_executor):
  """Not a lost worker: the same exception, once, no retry."""
  ex, _ = ray_executor
  bad = evaluate.episode_job(zero_policy,
                             evaluate.Scenario("ascent", tread=0.01))
  for name, runs in (("pool", executor.LocalPool(1)), ("ray", ex)):
    with pytest.raises(ValueError, match="shorter than a toe") as e:
      list(runs.map(bad, [FIRST]))
    assert "\n" not in str(e.value), name


def test_a_cell_with_failed_episodes_runs_again(tmp_path, capsys):
  key = {"episodes": 2}
  finished = evaluate._finished_cell  # pylint: disable=protected-access
  path = tmp_path / "cell.json"
  path.write_text(json.dumps({"cell_key": key, "failed_episodes": 1}))
  assert finished(path, key) is None
  assert "1 episodes failed last time" in capsys.readouterr().err
  path.write_text(json.dumps({"cell_key": key}))
  assert finished(path, key) == {"cell_key": key}


def _closed_port() -> int:
  with socket.socket() as s:
    s.bind(("127.0.0.1", 0))
    return s.getsockname()[1]


@pytest.mark.parametrize("argv, message", [
    (["--executor", "ray", "--ray-address", "127.0.0.1:{port}"],
     "--ray-address 127.0.0.1:{port}: nothing answers there"),
    (["--ray-address", "auto"], "--ray-address needs --executor ray"),
    (["--executor", "ray", "--retries", "-1"], "--retries -1: must be >= 0"),
])
def test_bad_executor_settings_are_one_line(zero_policy, capsys, argv,
                                            message):
  port = str(_closed_port())
  argv = [a.replace("{port}", port) for a in argv]
  code = evaluate.run([str(zero_policy), "--episodes", "1", "--no-progress",
                       *argv])
  err = capsys.readouterr().err.strip()
  assert code == 2 and "\n" not in err, err
  assert err.startswith(f"error: {message.replace('{port}', port)}"), err


def test_without_ray_the_error_says_how_to_install_it(zero_policy, capsys,
                                                      monkeypatch):
  monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails
  code = evaluate.run([str(zero_policy), "--episodes", "1", "--no-progress",
                       "--executor", "ray"])
  err = capsys.readouterr().err.strip()
  assert code == 2
  assert err == 'error: install the ray extra: pip install -e ".[ray]"', err


@pytest.mark.slow
def test_the_cli_starts_and_stops_its_own_ray(zero_policy, pool_rows,
                                              tmp_path):
  """`--executor ray` without an address: a local instance of --workers
  CPUs, gone when the command ends; the pool's report."""
  _need_ray()
  before = _raylets()
  out = tmp_path / "r.json"
  proc = subprocess.run(
      [sys.executable, "-m", "quadchair.evaluate", str(zero_policy),
       "--episodes", "4", "--riser", "0", "--config.episode_length_s=1.0",
       "--config.arrival.hold_s=0.5",
       "--seed", str(FIRST), "--executor", "ray", "--workers", "1",
       "--out", str(out),
       "--no-progress"],
      capture_output=True, text=True, timeout=300, check=False)
  assert proc.returncode == 0, proc.stderr[-2000:]
  assert _raylets() == before
  rows, meta = pool_rows
  want = evaluate.summarize(rows, SHORT, meta)
  got = strict_json(out.read_text())
  assert _timeless(got) == _timeless(strict_json(evaluate.to_json(want)))


def _raylets() -> int:
  """Ray node managers running on this machine (Linux)."""
  count = 0
  for cmdline in pathlib.Path("/proc").glob("[0-9]*/cmdline"):
    try:
      count += b"/raylet" in cmdline.read_bytes().split(b"\0")[0]
    except OSError:  # gone meanwhile
      pass
  return count


class _Canned(executor.Executor):
  """Trips without running them: a report per seed, `lost` ones Failed."""

  def __init__(self, lost=()):
    self.lost, self.asked = lost, []

  def map(self, job, items, here=None):
    for cfg, name in items:
      self.asked.append(cfg.seed)
      yield (cfg, name), (
          executor.Failed((cfg, name), 3, "ActorDiedError") if cfg.seed
          in self.lost else ({"task": cfg.task, "seed": cfg.seed,
                              "policy": name, "success": True},
                             b"mp4" if cfg.fps else None))


def test_trips_keep_what_comes_back_and_name_the_lost(zero_policy, tmp_path,
                                                      monkeypatch):
  trips = load_experiment("trips")
  shutil.copytree(zero_policy, tmp_path / "policies" / "ascent")
  args = argparse.Namespace(
      policies=tmp_path / "policies", out=tmp_path / "out", trips=3,
      riser=0.12, start_noise=(0.3, 0.1, 5.0), settle_s=2.0,
      videos=tmp_path / "figures", stairs=trips.STRAIGHT,
      spec=trip.named_trip_spec(trips.STRAIGHT, 0.12))
  ex = _Canned(lost={1})
  reports, lost = trips.run_task("ascent", args, ex)
  assert [r["seed"] for r in reports] == [0, 2] and lost == [1]
  seed0 = args.out / "ascent" / "0"
  assert (seed0 / "trip.mp4").read_bytes() == b"mp4"
  assert reports[0]["video"] == str(seed0 / "trip.mp4")
  assert json.loads((seed0 / "report.json").read_text()) == reports[0]
  assert not (args.out / "ascent" / "1").exists()
  again = _Canned()
  resumed, lost = trips.run_task("ascent", args, again)
  assert again.asked == [1] and not lost  # only the lost trip runs again
  assert [r["seed"] for r in resumed] == [0, 1, 2]
  assert resumed[0] == reports[0] and resumed[2] == reports[1]
  # Another riser: every trip again.
  args.spec = trip.named_trip_spec(trips.STRAIGHT, 0.10)
  trips.run_task("ascent", args, again)
  assert again.asked == [1, 0, 1, 2]
  # New trip rules: every trip again, as kept reports were judged by the old.
  monkeypatch.setattr(trip, "RULES", trip.RULES + 1)
  trips.run_task("ascent", args, again)
  assert again.asked == [1, 0, 1, 2, 0, 1, 2]
