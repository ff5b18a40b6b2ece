"""The CPU MuJoCo evaluator (issue 6) and the MJX/CPU agreement."""

import copy
import json
import math
import types

import jax
import jax.numpy as jp
import numpy as np
import pytest

from conftest import strict_json
from conftest import tiny_config
from quadchair import comfort
from quadchair import cpu_sim
from quadchair import curriculum
from quadchair import env as env_lib
from quadchair import evaluate
from quadchair import stairs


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
  assert len(light) == len(loaded) == 4
  assert all(a != b for a, b in zip(light, loaded))
  assert len(set(light)) > 1  # seeds differ: start noise reaches physics
  near, _ = reports["near"]
  stairs, _ = reports["stairs"]
  assert np.mean([r["success"] for r in near]) > 0.5
  # (No success on the stairs is asserted: a 7 m goal in a 4 s episode
  # cannot be reached whatever the physics, so it would test nothing.)
  assert [r["riser_m"] for r in stairs] == [0.12] * 4
  for r in flat + heavy + near + stairs:
    assert r["time_s"] > 0 and math.isfinite(r["seat_pitch_rms_deg"])
    assert r["success"] + r["fall"] + r["timeout"] == 1


def test_identical_seeds_identical_reports(reports):
  assert _strip(reports["flat"][0]) == _strip(reports["flat_again"][0])


def test_one_or_two_workers_same_report(reports):
  assert _strip(reports["flat"][0]) == _strip(reports["flat_two_workers"][0])


@pytest.mark.parametrize("name", ["flat", "near", "stairs"])
def test_report_summarizes_its_rows(reports, name):
  rows, meta = reports[name]
  report = evaluate.summarize(rows, evaluate.Scenario("ascent"), meta)
  wins = [r for r in rows if r["success"]]
  assert report["episodes"] == len(rows) == 4
  assert report["success_rate"] == len(wins) / 4
  assert report["success_ci95"] == list(evaluate.wilson(len(wins), 4))
  lo, hi = report["success_ci95"]
  assert lo <= report["success_rate"] <= hi
  assert report["falls"] == sum(r["fall"] for r in rows)
  assert report["timeouts"] == sum(r["timeout"] for r in rows)
  assert report["trunk_contacts"] == sum(r["trunk_contact"] for r in rows)
  assert report["seeds"] == [0, 1, 2, 3]
  if wins:
    assert report["time_to_goal_s"]["mean"] == pytest.approx(
        np.mean([r["time_s"] for r in wins]))
  else:
    assert report["time_to_goal_s"] is None
  for key in ("seat_pitch_peak_deg", "seat_roll_rms_deg",
              "passenger_acc_z_rms", "distance_made_good_m", "foot_slips"):
    values = [r[key] for r in rows]
    assert report[key]["mean"] == pytest.approx(np.mean(values)), key
    assert report[key]["max"] == pytest.approx(np.max(values)), key
  text = evaluate.table(report)
  assert f"success             {report['success_rate']:.3f}  (95% CI" in text


def test_report_has_iso_2631_comfort_at_the_seat(reports):
  rows = [r for name in ("flat", "heavy", "near", "stairs")
          for r in reports[name][0]]
  for r in rows:
    if r["time_s"] >= comfort.MIN_DURATION_S:
      assert r["seat_comfort_error"] == ""
      assert r["seat_aw_z"] > 0 and r["seat_vdv_z"] > 0
      assert r["seat_av"] == pytest.approx(math.sqrt(
          r["seat_aw_x"]**2 + r["seat_aw_y"]**2 + r["seat_aw_z"]**2))
      assert r["seat_mtvv_z"] >= r["seat_aw_z"] * 0.99
      assert r["seat_band"] == comfort.comfort_band(r["seat_av"])
    else:  # too short to weight: NaN and the reason, never a number
      assert "at least" in r["seat_comfort_error"]
      assert math.isnan(r["seat_aw_z"])
  report = evaluate.summarize(rows, evaluate.Scenario("ascent", riser=0.0),
                              reports["flat"][1])
  assert report["seat_band"]["mean"] == comfort.comfort_band(
      report["seat_av"]["mean"])
  assert "seat a_w x/y/z" in evaluate.table(report)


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


@pytest.fixture
def counted(monkeypatch, reports):
  """Calls of evaluate.run_episodes, as (riser, episodes).

  Each call returns `episodes` real rows from the flat runs at once: the
  grid's bookkeeping is under test here, the episodes are tested above.
  """
  calls = []
  rows, meta = reports["flat"]

  def run_episodes(path, scenario, episodes, workers, seed, progress=True,
                   executor=None, label=None):
    del path, workers, progress, executor, label
    calls.append((scenario.riser, episodes))
    return [{**r, "seed": seed + i} for i, r in enumerate(rows[:episodes])], meta

  monkeypatch.setattr(evaluate, "run_episodes", run_episodes)
  return calls


def test_resumed_grid_skips_finished_cells_and_reruns_stale_ones(
    zero_policy, tmp_path, counted):
  import shutil  # pylint: disable=import-outside-toplevel

  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  policy = shutil.copytree(zero_policy, tmp_path / "policy")
  out = tmp_path / "grid"
  spec = {"checkpoint": str(policy), "episodes": 1, "workers": 1,
          "axes": {"task": ["ascent"], "riser": [0.0, 0.12]}}
  first = evaluate.run_grid(spec, out, progress=False)
  assert counted == [(0.0, 1), (0.12, 1)]
  cells = sorted((out / "cells").iterdir())
  assert len(cells) == 2
  for cell in cells:  # strict JSON, NaN written as null
    report = strict_json(cell.read_text())
    assert report["cell_key"]["episodes"] == 1
  cells[1].unlink()  # as if the grid was interrupted before this cell
  counted.clear()
  assert evaluate.run_grid(spec, out, progress=False) == first
  assert counted == [(0.12, 1)]  # only the missing cell ran
  counted.clear()
  assert evaluate.run_grid(spec, out, progress=False) == first
  assert not counted  # nothing left to run
  assert (out / "table.csv").read_text().count("\n") == 3
  # Another episode count: every cell again.
  evaluate.run_grid({**spec, "episodes": 2}, out, progress=False)
  assert counted == [(0.0, 2), (0.12, 2)]
  # A retrained checkpoint at the same path: every cell again.
  _, params, meta = checkpoint.load_policy(policy)
  params = jax.tree_util.tree_map(lambda x: x + 1.0, params)
  checkpoint.export_policy(policy, params, {**meta, "env_steps": 640},
                           overwrite=True)
  counted.clear()
  evaluate.run_grid({**spec, "episodes": 2}, out, progress=False)
  assert counted == [(0.0, 2), (0.12, 2)]
  keys = [strict_json(c.read_text())["cell_key"]
          for c in sorted((out / "cells").iterdir())]
  assert {k["env_steps"] for k in keys} == {640}


@pytest.mark.parametrize("workers", [1, 2])
def test_bad_input_is_clear_and_loses_nothing(zero_policy, tmp_path, capsys,
                                              workers):
  out = tmp_path / "report.json"
  out.write_text("an earlier report")
  ck, task = str(zero_policy), ["--task", "ascent"]
  cases = [
      ([str(tmp_path / "missing"), *task], "does not exist"),
      ([ck, "--task", "descent"], "trained for 'ascent'"),
      ([ck, "--config.env.nope=1"], "unknown config key"),
      ([ck, "--config.ppo.learning_rate=1"], "env settings only"),
      ([ck, "--config.env.curriculum.kick_min=nan"],
       "env.curriculum.kick_min=nan: must be a finite number"),
      ([ck, "--config.env.sim_dt=0.003"], "must be a multiple of"),
      ([ck, "--riser", "nan"], "--riser nan: must be a finite number"),
      ([ck, "--riser", "inf"], "--riser inf: must be a finite number"),
      ([ck, "--riser", "-0.1"], "must be >= 0"),
      ([ck, "--mass", "inf"], "--mass inf: must be a finite number"),
      ([ck, "--mass", "-5"], "passenger mass in (0, 200]"),
      ([ck, "--tread", "nan"], "--tread nan: must be a finite number"),
      ([ck, "--width", "inf"], "--width inf: must be a finite number"),
      ([ck, "--steps", "0"], "--steps 0: give a whole number"),
      ([ck, "--start-noise", "nan,10"], "--start-noise nan: must be"),
      ([ck, "--start-noise=-1,10"], "must be >= 0"),
      ([ck, "--episodes", "0"], "must be at least 1"),
      ([ck, "--tread", "0.01"], "shorter than a toe"),  # caught by StairSpec
      ([ck, "--config.env.lidar.num_azimuth=8"],
       "checkpoint expects observation sizes"),
  ]
  for argv, message in cases:  # a case's own --episodes comes last, wins
    code = evaluate.run(["--episodes", "1", *argv, "--workers", str(workers),
                         "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and "\n" not in err, (argv, err)
    assert out.read_text() == "an earlier report"


def test_two_workers_on_a_bad_staircase_fail_fast(zero_policy):
  """The case that hung: a pool whose initializer fails respawns forever."""
  import subprocess  # pylint: disable=import-outside-toplevel
  import sys  # pylint: disable=import-outside-toplevel

  proc = subprocess.run(
      [sys.executable, "-m", "quadchair.evaluate", str(zero_policy),
       "--tread", "0.01", "--workers", "2", "--episodes", "4",
       "--no-progress"],
      capture_output=True, text=True, timeout=120, check=False)
  err = proc.stderr.strip().splitlines()
  assert proc.returncode == 2 and err[-1].startswith(
      "error: env.stairs: tread=0.01"), err


def test_a_failing_worker_process_raises_instead_of_respawning(
    zero_policy, monkeypatch):
  from quadchair import executor  # pylint: disable=import-outside-toplevel

  monkeypatch.setattr(executor, "_STATE", None)
  scenario = evaluate.Scenario("ascent", tread=0.01)
  executor._init_process(evaluate.episode_job(zero_policy, scenario))  # pylint: disable=protected-access
  with pytest.raises(Exception, match="shorter than a toe"):
    executor._run_in_process(0)  # pylint: disable=protected-access


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"axes": {"task": ["descent"]}}, "no checkpoint for task 'descent'"),
        ({"checkpoint": {"ascent": "CK"}, "axes": {"task": ["descent"]}},
         "no checkpoint for task 'descent'"),
        ({"checkpoint": "CK", "axes": {"task": ["ascent"], "riser": 0.1}},
         "grid axis 'riser' must be a non-empty list"),
        ({"checkpoint": "CK", "axes": {"task": ["ascent"], "seed": [0.5]}},
         "takes whole numbers"),
        ({"checkpoint": "CK", "episodes": "many",
          "axes": {"task": ["ascent"]}}, "'episodes' must be a whole number"),
        ({"checkpoint": "CK", "axes": {"task": ["ascent"],
                                       "riser": [0.0, float("nan")]}},
         "--riser nan: must be a finite number"),
        ({"checkpoint": "CK", "axes": {"task": ["ascent"],
                                       "stairs": ["straight", "helix"]}},
         "--stairs: unknown scene 'helix'"),
        ([1, 2], "give a JSON object"),
    ],
)
def test_bad_grids_are_one_line_before_any_cell_runs(
    zero_policy, tmp_path, capsys, counted, spec, message):
  text = json.dumps(spec).replace('"CK"', json.dumps(str(zero_policy)))
  grid = tmp_path / "grid.json"
  grid.write_text(text)
  code = evaluate.run(["--grid", str(grid), "--no-progress"])
  err = capsys.readouterr().err.strip()
  assert code == 2 and message in err and "\n" not in err, err
  assert not counted and not (tmp_path / "grid").exists()


@pytest.mark.slow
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
  state = jax.jit(env.reset_at)(key, cur)
  obs = state.obs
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


def test_report_isstrict_json(reports):
  rows, meta = reports["stairs"]
  report = evaluate.summarize(rows, evaluate.Scenario("ascent", riser=0.12),
                              meta)
  report["rows"] = rows
  assert any(math.isnan(r["time_to_goal_s"]) for r in rows)  # NaN inside
  back = strict_json(evaluate.to_json(report))
  assert back["episodes"] == 4 and back["seeds"] == [0, 1, 2, 3]
  assert [r["time_to_goal_s"] for r in back["rows"]] == [
      None if math.isnan(r["time_to_goal_s"]) else r["time_to_goal_s"]
      for r in rows]


def test_on_the_flight_is_from_first_toe_off_the_start_to_last_on_the_goal():
  worker = evaluate.Worker.__new__(evaluate.Worker)  # geometry only
  worker.sim = types.SimpleNamespace(env=types.SimpleNamespace(
      arena=types.SimpleNamespace(built=stairs.build(stairs.StairSpec()))))
  levels = (0.0, 1.2, 0.12)  # start floor, top landing (m), riser (m)

  def toes(*xs):
    return np.array([[x, y, 0.0] for x, y in zip(xs, (0.3, -0.3, 0.3, -0.3))])

  assert not worker._on_flight(toes(-1.0, -1.0, -1.6, -1.6), levels)  # pylint: disable=protected-access
  assert worker._on_flight(toes(0.05, -0.5, -1.0, -1.0), levels)  # pylint: disable=protected-access
  assert worker._on_flight(toes(3.4, 3.4, 2.5, 2.5), levels)  # pylint: disable=protected-access
  assert not worker._on_flight(toes(3.6, 3.6, 3.0, 3.0), levels)  # pylint: disable=protected-access


def test_seat_pitch_is_also_measured_from_its_set_posture(reports):
  rows = [r for name in ("flat", "stairs") for r in reports[name][0]]
  for r in rows:
    # The smoke preset does not recline: from level = from the set posture.
    assert r["seat_pitch_from_set_peak_deg"] == pytest.approx(
        r["seat_pitch_peak_deg"])
    assert r["seat_pitch_from_set_rms_deg"] == pytest.approx(
        r["seat_pitch_rms_deg"])
  for r in reports["flat"][0]:  # no flight on a flat "staircase"
    assert r["flight_s"] == 0.0
    assert math.isnan(r["seat_pitch_from_set_flight_peak_deg"])
  report = evaluate.summarize(rows, evaluate.Scenario("ascent"),
                              reports["flat"][1])
  assert "on the flight" in evaluate.table(report)


def test_slide_travel_counts_each_side_against_its_own_stroke():
  q = np.array([[0.15, -0.15], [-0.075, 0.02]])  # m; steps x slides
  used = evaluate.stroke_used(q, [(-0.15, 0.20), (-0.04, 0.04)])
  np.testing.assert_allclose(used, [[0.75, 3.75], [0.5, 0.5]])


def test_the_seat_slides_travel_is_reported(zero_policy, reports):
  """Peak travel per slide as a fraction of its stroke, and time on the
  end stops: a 5 mm fore-aft stroke is run into its stops by the gait; no
  slide, no number."""
  for r in reports["flat"][0]:  # the smoke preset's seat has no slides
    assert all(math.isnan(r[f"seat_stroke_{a}_peak"]) for a in "xyz")
    assert math.isnan(r["seat_on_stops_s"])
  sprung = evaluate.Scenario("ascent", riser=0.0, extra=(
      ("chair.suspension.enabled", "True"),
      ("chair.suspension.fore_aft_hz", "0.5"),
      ("chair.suspension.horizontal_stroke", "0.005")))
  rows, meta = evaluate.run_episodes(zero_policy, sprung, 1, 1, 0, False)
  r = rows[0]
  assert math.isnan(r["seat_stroke_y_peak"])
  assert 0.0 < r["seat_stroke_z_peak"] < evaluate.ON_STOP
  assert r["seat_stroke_x_peak"] >= evaluate.ON_STOP  # soft stops: past 1
  assert 0.0 < r["seat_on_stops_s"] <= r["time_s"]
  report = evaluate.summarize(rows, sprung, meta)
  assert "s on the stops" in evaluate.table(report)


def test_a_named_staircase_replaces_the_trained_one(zero_policy, reports):
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  meta = checkpoint.load_policy(zero_policy)[2]
  spiral = evaluate.env_config(meta, evaluate.Scenario("ascent",
                                                       stairs="spiral"))
  assert spiral.stairs.kind == "spiral"
  assert spiral.curriculum.kick_max == pytest.approx(0.16)  # its own riser
  where = evaluate.staircase(spiral)
  tread = 1.2 * math.radians(24.0)  # the arc at the annulus's middle
  assert where["tread"] == pytest.approx(tread, abs=1e-4)
  assert where["pitch_deg"] == pytest.approx(
      math.degrees(math.atan2(0.16, tread)), abs=0.05)
  steep = evaluate.env_config(meta, evaluate.Scenario(
      "ascent", stairs="steep_18", riser=0.10))
  assert steep.curriculum.kick_max == pytest.approx(0.10)  # --riser wins
  assert evaluate.staircase(steep)["pitch_deg"] == pytest.approx(
      math.degrees(math.atan2(0.10, 0.28)), abs=0.05)
  turn = evaluate.env_config(meta, evaluate.Scenario(
      "ascent", stairs="l_shaped", first_flight=3))
  assert (turn.stairs.kind, turn.stairs.first_flight) == ("l_shaped", 3)
  # Every report says what was climbed.
  _, ran = reports["stairs"]
  assert ran["staircase"]["kind"] == "straight"
  assert ran["staircase"]["pitch_deg"] == pytest.approx(21.8, abs=0.05)


def test_a_policy_trained_on_a_mix_is_judged_on_one_staircase(zero_policy):
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  meta = copy.deepcopy(checkpoint.load_policy(zero_policy)[2])
  meta["config"]["env"]["mix"]["stairs"] = ("straight", "steep_20")
  meta["config"]["env"]["mix"]["weights"] = (0.5, 0.5)
  meta["config"]["env"]["curriculum"]["by_stairs"] = True
  env = evaluate.env_config(meta, evaluate.Scenario("ascent",
                                                    stairs="narrow"))
  assert tuple(env.mix.stairs) == () and not env.curriculum.by_stairs
  env_lib.check_config(env)  # what StairEnv checks: no mix left behind


@pytest.mark.parametrize("changes, message", [
    (dict(stairs="helix"), "--stairs: unknown scene 'helix'"),
    (dict(stairs="spiral", inner_radius=1.5),
     "env.stairs: spiral annulus narrower than the robot"),
    (dict(stairs="spiral", step_angle=40.0), "env.stairs: spiral turns too"),
    (dict(stairs="l_shaped", first_flight=10),
     "env.stairs: first_flight=10 must lie in"),
    (dict(riser=0.31), "above the legs' reach"),
])
def test_a_staircase_that_cannot_be_built_or_walked_is_one_line(
    zero_policy, changes, message):
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  meta = checkpoint.load_policy(zero_policy)[2]
  with pytest.raises(evaluate.EvalError, match=message) as e:
    evaluate.env_config(meta, evaluate.Scenario("ascent", **changes))
  assert "\n" not in str(e.value)


def test_the_shipped_staircase_grid_covers_the_set_both_ways():
  import pathlib  # pylint: disable=import-outside-toplevel

  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  root = pathlib.Path(__file__).resolve().parent.parent
  spec = json.loads((root / "experiments/stairs/grid.json").read_text())
  cells = [c for _, c in evaluate.grid_cells(spec)]
  assert {(c["task"], c["stairs"]) for c in cells} == {
      (t, n) for t in ("ascent", "descent") for n in stairs.EVALUATION_SET}
  for c in cells:  # each builds for its shipped policy, before any episode
    policy = root / spec["checkpoint"][c["task"]]
    meta = checkpoint.load_policy(policy)[2]
    env = evaluate.env_config(meta, evaluate._cell_scenario(c))  # pylint: disable=protected-access
    assert env.stairs.kind == stairs.scene_spec(c["stairs"]).kind
