"""The CPU MuJoCo evaluator (issue 6) and the MJX/CPU agreement."""

import json
import math

import jax
import jax.numpy as jp
import numpy as np
import pytest

from conftest import export_zero_policy
from conftest import tiny_config
from quadchair import cpu_sim
from quadchair import curriculum
from quadchair import env as env_lib
from quadchair import evaluate


@pytest.fixture(scope="module")
def zero_policy(tmp_path_factory):
  """An exported policy whose deterministic action is exactly zero."""
  return export_zero_policy(tiny_config(),
                            tmp_path_factory.mktemp("zero") / "policy")


@pytest.fixture(scope="module")
def reports(zero_policy):
  flat = evaluate.Scenario("ascent", riser=0.0)
  heavy = evaluate.Scenario("ascent", riser=0.0, mass=57.0)
  # The goal in reach of the open-loop gait on the flat "staircase"; the
  # paper's 12 cm stairs with the goal on the upper landing.
  near = evaluate.Scenario("ascent", riser=0.0,
                           extra=(("curriculum.distance_max", "0.8"),))
  stairs = evaluate.Scenario("ascent", riser=0.12,
                             extra=(("curriculum.distance_max", "7.0"),))
  return {
      "flat": evaluate.run_episodes(zero_policy, flat, 4, 1, 0, False),
      "flat_again": evaluate.run_episodes(zero_policy, flat, 4, 1, 0, False),
      "flat_two_workers": evaluate.run_episodes(zero_policy, flat, 4, 2, 0,
                                                False),
      "heavy": evaluate.run_episodes(zero_policy, heavy, 4, 1, 0, False),
      "near": evaluate.run_episodes(zero_policy, near, 4, 1, 0, False),
      "stairs": evaluate.run_episodes(zero_policy, stairs, 4, 1, 0, False),
  }


def _strip(rows):
  """Rows without wall time, NaN as None (NaN != NaN once pickled)."""
  return [{k: None if isinstance(v, float) and math.isnan(v) else v
           for k, v in r.items() if k != "wall_s"} for r in rows]


def test_numbers_come_from_rollouts(reports):
  flat, _ = reports["flat"]
  heavy, _ = reports["heavy"]
  # The same open-loop gait with a 10 kg and a 57 kg passenger: only the
  # rollouts, not constants, can make the two reports differ.
  assert [r["mass_kg"] for r in heavy] == [57.0] * 4
  # (Distance made good is not enough: both may reach the goal, where it
  # only depends on the seeded start.)
  light = [(r["time_s"], r["energy_j"]) for r in flat]
  loaded = [(r["time_s"], r["energy_j"]) for r in heavy]
  assert all(a != b for a, b in zip(light, loaded))
  assert len(set(light)) > 1  # seeds differ: start noise reaches physics
  near, _ = reports["near"]
  stairs, _ = reports["stairs"]
  assert np.mean([r["success"] for r in near]) > 0.5
  assert not any(r["success"] for r in stairs)
  assert [r["riser_m"] for r in stairs] == [0.12] * 4
  for r in flat + heavy + near + stairs:
    assert r["time_s"] > 0 and math.isfinite(r["seat_pitch_rms_deg"])
    assert r["success"] + r["fall"] + r["timeout"] == 1


def test_identical_seeds_identical_reports(reports):
  assert _strip(reports["flat"][0]) == _strip(reports["flat_again"][0])


def test_one_or_two_workers_same_report(reports):
  assert _strip(reports["flat"][0]) == _strip(reports["flat_two_workers"][0])


def test_report_has_the_wheelchair_numbers(reports):
  rows, meta = reports["flat"]
  report = evaluate.summarize(rows, evaluate.Scenario("ascent", riser=0.0),
                              meta)
  for key in ("success_rate", "success_ci95", "falls", "timeouts",
              "time_to_goal_s", "distance_made_good_m", "seat_pitch_peak_deg",
              "seat_roll_rms_deg", "passenger_acc_z_rms",
              "passenger_acc_z_hz", "foot_slips", "trunk_contacts"):
    assert key in report, key
  text = evaluate.table(report)
  assert "95% CI" in text


def test_wilson_interval():
  lo, hi = evaluate.wilson(95, 100)
  assert lo == pytest.approx(0.8883, abs=1e-3)
  assert hi == pytest.approx(0.9785, abs=1e-3)
  assert evaluate.wilson(0, 10)[0] == 0.0


def test_sampling_gap_flags_only_real_gaps():
  same = evaluate.sampling_gap(np.array([1] * 45 + [0] * 5),
                               np.array([1] * 44 + [0] * 6))
  assert not same["significant"]
  far = evaluate.sampling_gap(np.array([1] * 45 + [0] * 5),
                              np.array([1] * 10 + [0] * 40))
  assert far["significant"]


def test_resumed_grid_gives_the_same_table(zero_policy, tmp_path):
  spec = {"checkpoint": str(zero_policy), "episodes": 2, "workers": 1,
          "axes": {"task": ["ascent"], "riser": [0.0, 0.12]}}
  first = evaluate.run_grid(spec, tmp_path, progress=False)
  cells = sorted((tmp_path / "cells").iterdir())
  assert len(cells) == 2
  cells[1].unlink()  # as if the grid was interrupted before this cell
  again = evaluate.run_grid(spec, tmp_path, progress=False)
  assert first == again
  assert (tmp_path / "table.csv").read_text().count("\n") == 3


def test_bad_input_is_clear_and_leaves_nothing(zero_policy, tmp_path, capsys):
  out = tmp_path / "report.json"
  cases = [
      ([str(tmp_path / "missing"), "--task", "ascent"], "does not exist"),
      ([str(zero_policy), "--task", "descent"], "trained for 'ascent'"),
      ([str(zero_policy), "--task", "ascent", "--config.env.nope=1"],
       "unknown config key"),
      ([str(zero_policy), "--task", "ascent",
        "--config.env.lidar.num_azimuth=8", "--episodes", "1"],
       "checkpoint expects observation sizes"),
  ]
  for argv, message in cases:
    code = evaluate.run([*argv, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and "\n" not in err, err
    assert not out.exists()


def test_mjx_and_cpu_agree_on_the_first_decisions():
  """Same start, same random actions: MJX (float32) vs C MuJoCo (float64).

  Tolerance 1e-4 m / 1e-4 rad over 10 decisions (40 physics steps) of a
  walking robot: float32 rounding, four orders below a gait's scale.
  """
  cfg = tiny_config().env
  env = env_lib.StairEnv(cfg)
  sim = cpu_sim.CpuSim(cfg, env)
  key = jax.random.PRNGKey(3)
  cur = curriculum.State(jp.int32(0), jp.int32(0), jp.int32(0))
  data, info, obs = jax.jit(env._reset_episode)(key, cur)  # pylint: disable=protected-access
  from brax.envs.base import State  # pylint: disable=import-outside-toplevel

  state = State(data, obs, jp.zeros(()), jp.zeros(()),
                env._zero_metrics(), info)  # pylint: disable=protected-access
  obs_cpu = sim.reset(key)
  assert np.abs(np.asarray(obs["state"]) - np.asarray(obs_cpu["state"])).max() < 1e-5
  step = jax.jit(env.step)
  actions = 0.5 * jax.random.uniform(jax.random.PRNGKey(9),
                                     (10, env.action_size), minval=-1,
                                     maxval=1)
  for a in actions:
    state = step(state, a)
    _, out, _ = sim.step(a)
    assert not bool(out["done"])
    err = np.abs(np.asarray(state.pipeline_state.qpos) - sim.data.qpos)
    assert err[:3].max() < 1e-4 and err[7:].max() < 1e-4
    assert float(state.reward) == pytest.approx(float(out["reward"]),
                                                abs=1e-4)


def test_report_json_roundtrip(reports, tmp_path):
  rows, meta = reports["stairs"]
  report = evaluate.summarize(rows, evaluate.Scenario("ascent", riser=0.12),
                              meta)
  path = tmp_path / "r.json"
  evaluate._write_atomic(path, json.dumps(report))  # pylint: disable=protected-access
  assert json.loads(path.read_text())["episodes"] == 4
