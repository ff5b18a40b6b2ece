"""The whole trip in C MuJoCo (issue 8): drive, find the stairs, transform,
climb, transform back, drive to the goal.

The phases that need no stair policy run for real on the trip scene with a
57 kg passenger. The climb itself is tested twice: with the open-loop TG
(an exported zero policy) on a staircase of riser 0 and a 1.1 m climb goal,
through the command line, so every phase and the report run end to end. The
trip on the real staircase needs a trained stair policy (`python -m
quadchair.trip --policy models/policies/ascent ...`; experiments/trips.py
runs the shipped policies over many seeds).
"""

import json
import math

import numpy as np
import pytest

from conftest import export_zero_policy
from quadchair import comfort
from quadchair import config as config_lib
from quadchair import stairs
from quadchair import suspension
from quadchair import trip
from quadchair import wheeled

TASKS = ("ascent", "descent")
STOP_TOL = 0.03  # m, wheeled stop vs its target
WALK_START_TOL = 0.03  # m, walking stance vs the policy's start (its
# training start noise is +-0.15 m)
LIDAR_TOL = 0.03  # m, stair distance from the LiDAR at the stop vs truth
GOAL_TOL = 0.05  # m, final stop vs the trip goal


def _phases(task, riser):
  """drive + to_walk, then (stood at the climb's goal) to_wheel + drive."""
  cfg = trip.TripConfig(task=task, spec=trip.trip_spec(riser=riser), fps=0)
  t = trip.Trip(cfg)
  t.reset()
  t.drive_to_stairs()
  t.to_walk()
  before = dict(t.events)
  t.place_walking(t.course.climb_goal_x)
  t.to_wheel()
  t.drive_to_goal()
  report = t.report()
  t.close()
  return t, before, report


@pytest.fixture(scope="module", params=TASKS)
def stairs_run(request):
  return _phases(request.param, 0.12)


@pytest.fixture(scope="module")
def flat_run():
  return _phases("ascent", 0.0)


@pytest.mark.slow
def test_lidar_finds_the_stairs(stairs_run):
  t, ev, _ = stairs_run
  assert ev["stop_source"] == "lidar"
  # Seen while still cruising: at least the braking distance ahead.
  brake = trip.CRUISE**2 / (2 * trip.BRAKE)
  assert ev["lidar_first_seen_true_m"] > t.course.stop_standoff + brake
  # The first riser's face (ascent) is exact; the top edge (descent) is
  # estimated on the safe side, short by the rays' footprint spacing.
  first = ev["lidar_first_seen_m"] - ev["lidar_first_seen_true_m"]
  assert -0.15 <= first <= 0.005
  last = ev["lidar_last_m"] - ev["lidar_last_true_m"]
  assert -LIDAR_TOL <= last <= 0.005


@pytest.mark.slow
def test_drive_stops_where_the_policy_starts(stairs_run):
  _, ev, _ = stairs_run
  assert abs(ev["stop_x"] - ev["stop_target_x"]) <= STOP_TOL
  assert abs(ev["walk_start_x"] - ev["walk_start_target_x"]) <= WALK_START_TOL


@pytest.mark.slow
def test_transitions_keep_the_bounds(stairs_run):
  _, _, report = stairs_run
  for name in ("to_walk", "to_wheel"):
    tr = report["transitions"][name]
    assert tr["within_bounds"], (name, tr)
    assert tr["min_legs_in_contact"] == 4
    assert tr["trunk_pitch_peak_deg"] <= math.degrees(
        wheeled.TRANSITION_MAX_TILT)
    assert tr["seat_pitch_peak_deg"] <= math.degrees(
        wheeled.TRANSITION_MAX_SEAT_PITCH)


@pytest.mark.slow
def test_drive_to_goal_stops_in_the_goal(stairs_run):
  t, _, report = stairs_run
  assert np.all(t.goal_offset() <= GOAL_TOL)
  assert report["success"], report["failure"]


@pytest.mark.slow
def test_report_has_energy_and_comfort_per_phase(stairs_run):
  _, _, report = stairs_run
  for name in ("drive", "to_walk", "to_wheel", "drive_goal"):
    p = report["phases"][name]
    assert p["duration_s"] > 0 and p["energy_J"] > 0
    assert p["energy_positive_J"] <= p["energy_J"]
    assert math.isfinite(p["passenger_acc_z_rms"])
  wheels = report["modes"]["wheels"]
  assert wheels["distance_m"] > 8.0
  # On wheels at 1 m/s: a few tens of J/m at most (the servos hold still).
  assert 0 < wheels["energy_per_m_J"] < 100.0
  assert wheels["passenger_acc_z_rms"] < 0.2


@pytest.mark.slow
def test_report_has_iso_2631_comfort_per_phase_and_mode(stairs_run):
  _, _, report = stairs_run
  phases, modes = report["phases"], report["modes"]
  for p in [phases[n] for n in ("drive", "to_walk", "to_wheel",
                                "drive_goal")] + list(modes.values()):
    assert "seat_comfort_error" not in p
    assert p["seat_band"] == comfort.comfort_band(p["seat_av"])
    assert p["seat_mtvv_z"] >= 0 and p["seat_roll_peak_deg"] >= 0
  # Doses add: the wheels' VDV^4 is the sum of its two drives'.
  for ax in "xyz":
    assert modes["wheels"][f"seat_vdv_{ax}"]**4 == pytest.approx(
        phases["drive"][f"seat_vdv_{ax}"]**4
        + phases["drive_goal"][f"seat_vdv_{ax}"]**4)
  # Rolling on a flat floor is gentle next to the standard's bands.
  assert modes["wheels"]["seat_aw_z"] < 0.1


@pytest.mark.slow
def test_a_recording_too_short_to_weight_says_so():
  t = trip.Trip(trip.TripConfig(fps=0))
  t.reset()
  t.rec.begin("short")
  for _ in range(100):  # 0.5 s, then a break in the physics
    t.step()
  t.place_walking(t.course.walk_start_x)
  t.rec.begin("long")
  for _ in range(600):  # 3 s
    t.step()
  report = t.rec.report()
  t.close()
  assert "shorter than 2 s" in report["short"]["seat_comfort_error"]
  assert "seat_aw_z" not in report["short"]
  assert math.isfinite(report["long"]["seat_aw_z"])


@pytest.mark.slow
def test_only_the_trips_own_phases_level_the_seat():
  """The recorder writes no control, so the climb keeps the env's (active)
  seat force; the trip's own step adds the passive levelling force."""
  env_cfg = config_lib.load_preset("ascent").env  # suspension + skyhook on
  t = trip.Trip(trip.TripConfig(fps=0), env_cfg=env_cfg)
  t.place_walking(t.course.walk_start_x, settle_s=0.1)
  act = t.ids.suspension_act
  assert act >= 0
  t.rec.begin("climb")
  t.data.ctrl[act] = 123.0  # N, as if set by the env's controller
  t.rec.step()
  assert t.data.ctrl[act] == 123.0
  t.rec.begin("drive")
  t.step()
  sprung = suspension.structure_mass(t.model, t.ids.seat_body,
                                     t.ids.passenger)
  want = suspension.leveling_force(
      sprung + t.model.body_mass[t.ids.passenger],
      t.data.xmat[t.ids.trunk].reshape(3, 3),
      t.data.qpos[t.ids.chair_qpos[0]], np)
  t.close()
  assert want > 300.0  # N: the seat and a 57 kg passenger
  assert t.data.ctrl[act] != 123.0
  assert abs(t.data.ctrl[act] - want) < 0.05 * want  # one step later


def test_env_overrides_set_what_the_policy_does_not_command():
  """A card's evaluation settings (here the presets' seat springs) reach
  the trip's env and its report."""
  sets = (("chair.suspension.enabled", "True"),
          ("chair.suspension.fore_aft_hz", "1.0"))
  t = trip.Trip(trip.TripConfig(fps=0, env_overrides=sets))
  assert t.env.config.chair.suspension.fore_aft_hz == 1.0
  assert len(t.ids.horizontal_act) == 1
  assert t.report()["env_overrides"] == [list(kv) for kv in sets]
  t.close()


@pytest.mark.slow
def test_start_noise_moves_the_start_by_seed():
  """With start noise each seed starts elsewhere (within the bounds); seed
  and noise 0 keep the nominal start."""
  starts = []
  for seed, noise in ((0, (0.0, 0.0, 0.0)), (1, (0.3, 0.1, 5.0)),
                      (2, (0.3, 0.1, 5.0))):
    t = trip.Trip(trip.TripConfig(fps=0, seed=seed, start_noise=noise))
    t.reset()
    starts.append((t.trunk_x() - t.course.start_x,
                   float(t.data.xpos[t.ids.trunk][1])))
    t.close()
  (x0, y0), (x1, y1), (x2, y2) = starts
  assert abs(y0) < 0.01 and abs(x1 - x2) > 1e-3
  assert max(abs(x1 - x0), abs(x2 - x0)) <= 0.3 + 0.02
  assert max(abs(y1), abs(y2)) <= 0.1 + 0.02


def test_a_named_straight_flight_keeps_the_trips_corridors():
  steep = trip.named_trip_spec("steep_18")
  assert (steep.riser, steep.tread) == (0.18, 0.28)
  assert steep.floor_length == trip.trip_spec().floor_length
  assert trip.named_trip_spec("straight") == trip.trip_spec()
  assert trip.named_trip_spec("narrow", riser=0.1).width == 1.2
  assert trip.named_trip_spec("l_shaped").landing_length == 8.0
  with pytest.raises(trip.TripError, match="use --stairs straight --riser 0"):
    trip.named_trip_spec("flat")
  with pytest.raises(stairs.StairError, match="unknown scene 'atrium'"):
    trip.named_trip_spec("atrium")


def test_the_straight_course_is_the_x_axis():
  """Both lanes of the paper's staircase are the x axis, so the straight
  trip's plan (and its reports) keep their numbers bit for bit."""
  t = trip.Trip(trip.TripConfig(fps=0))
  c, spec = t.course, t.cfg.spec
  t.close()
  assert c.approach == c.departure == trip.Lane(0.0, 0.0)
  x_land = (spec.num_steps - 1) * spec.tread
  assert (c.start_x, c.stair_x, c.walk_start_x) == (-7.0, 0.0, -2.0)
  assert c.goal_x == x_land + spec.landing_length - 1.0
  assert c.departure.point(c.goal_x) == (c.goal_x, 0.0)


# ---------------------------------------------------------------------------
# Turning staircases: the plan and the stair finder (no policy)
# ---------------------------------------------------------------------------

TURNING = [(name, task) for name in ("l_shaped", "spiral_12")
           for task in TASKS]


@pytest.fixture(scope="module", params=TURNING, ids="-".join)
def turning(request):
  name, task = request.param
  t = trip.Trip(trip.TripConfig(task=task, spec=trip.named_trip_spec(name),
                                fps=0))
  yield t
  t.close()


def _height(t, lane, x):
  return float(t.env.arena.built.surface_height(*lane.point(x), t.riser))


def _tangent(xy) -> float:
  """Heading (rad) of the counter-clockwise tangent at plan point `xy`."""
  return math.atan2(xy[1], xy[0]) + math.pi / 2


def test_turning_lanes_face_up_the_flight_they_meet(turning):
  c, spec = turning.course, turning.cfg.spec
  up = c.approach if c.travel > 0 else c.departure  # the bottom lane
  top = c.departure if c.travel > 0 else c.approach
  if spec.kind == "l_shaped":
    assert (up.heading, top.heading) == (0.0, math.pi / 2)
    assert top.across((2.2, 0.0)) == pytest.approx(0.0)  # second flight
  else:  # tangents of the walking circle at the starts
    for lane in (up, top):
      pose = lane.point(c.walk_start_x if lane is c.approach
                        else c.climb_goal_x)
      assert math.hypot(*pose) == pytest.approx(1.2)
      assert math.remainder(lane.heading - _tangent(pose),
                            2 * math.pi) == pytest.approx(0.0)


def test_turning_approach_ends_at_the_stairs_start(turning):
  """Just before the stairs' start (along the travel) the floor or landing
  is level with the start; just past it the first riser rises (ascent) or
  the top edge drops (descent). The drive runs toward the stairs to the
  stop, from which the walking transition ends at the policy's start."""
  t, c = turning, turning.course
  lane, eps = c.approach, 0.01
  before = _height(t, lane, c.stair_x - c.travel * eps)
  after = _height(t, lane, c.stair_x + c.travel * eps)
  start = _height(t, lane, c.start_x)
  assert before == pytest.approx(start)
  assert after - before == pytest.approx(c.travel * t.riser)
  path = [c.travel * x for x in (c.start_x, c.stop_target_x(), c.stair_x)]
  assert path == sorted(path)
  end = stairs.lanes(t.env.arena.built)[
      "bottom" if c.travel > 0 else "top"].end
  back = c.travel * (c.start_x - lane.along(end))  # m from the floor's end
  if t.cfg.spec.kind == "spiral":  # no room to drive: start at the stop
    assert c.start_x == c.stop_target_x() and back < t.cfg.margin
  else:
    assert back == pytest.approx(t.cfg.margin)
  shift = wheeled.walk_shift(t.geom, t.env.stance)
  reach = np.abs(wheeled.contact_points(t.geom, np.zeros(4))[:, 0]).max()
  if t.cfg.spec.kind == "spiral" and c.travel < 0:  # too near the edge:
    assert c.stop_standoff == reach + trip.WHEEL_CLEARANCE  # stop short
  else:
    assert c.walk_start_x - c.stop_target_x() == pytest.approx(shift)
    assert c.stop_standoff > reach + trip.WHEEL_CLEARANCE
  walk = t.env.arena.built.start(t.cfg.task)
  assert lane.point(c.walk_start_x) == pytest.approx((walk.x, walk.y))
  assert c.approach.heading == walk.yaw


def test_turning_departure_goal_lies_on_the_floor_or_landing(turning):
  t, c, spec = turning, turning.course, turning.cfg.spec
  lane = c.departure
  top = (spec.num_steps + (spec.kind == "spiral")) * t.riser
  level = top if c.travel > 0 else 0.0
  half = t.env.arena.goal_halves[t.goal_index][0]  # the env's goal region
  for dx in (-half, 0.0, half):  # along the lane: level
    assert _height(t, lane, c.goal_x + dx) == pytest.approx(level)
  climb_goal = t.env.arena.goal_center(t.goal_index)
  assert lane.across(climb_goal) == pytest.approx(0.0, abs=1e-9)
  lanes = stairs.lanes(t.env.arena.built)
  end = lanes["top" if c.travel > 0 else "bottom"].end
  room = c.travel * (lane.along(end) - c.climb_goal_x)  # m past the goal
  ahead = c.travel * (c.goal_x - c.climb_goal_x)
  if spec.kind == "l_shaped":  # 8 m of floor or landing: drive on 5 m,
    assert ahead == pytest.approx(5.0)  # stopping the margin short of
    assert room - ahead == pytest.approx(t.cfg.margin)  # the end wall
  else:  # the spiral's ends lie within the margin: stop in the goal
    assert 0.5 < room < t.cfg.margin
    assert ahead == 0.0


@pytest.mark.parametrize("task", TASKS)
def test_stair_finder_sees_the_l_shaped_flights_on_its_approach(task):
  """On wheels 2.5 m before the stairs' start along the approach (ascent:
  the first riser ahead along x; descent: the second flight's top edge
  behind along -y), the LiDAR finds it within a few cm."""
  t = trip.Trip(trip.TripConfig(task=task, spec=trip.named_trip_spec(
      "l_shaped"), fps=0))
  c = t.course
  x = c.stair_x - c.travel * 2.5
  wheeled.place_on_wheels(t.model, t.data, t.ids, t.geom,
                          c.approach.point(x), c.approach.heading,
                          t.floor_z(c.approach.point(x)), t.descent)
  events = {}
  remaining = trip.StairFinder(t.model, t.data, t.ids, c, events)()
  t.close()
  assert events["stop_source"] == "lidar"
  assert events["lidar_first_seen_true_m"] == pytest.approx(2.5, abs=0.01)
  assert -0.15 <= events["lidar_first_seen_m"] - 2.5 <= 0.01
  assert remaining == events["lidar_first_seen_m"] - c.stop_standoff


def test_bad_start_noise_is_refused():
  with pytest.raises(trip.TripError, match="start_noise"):
    trip.TripConfig(start_noise=(math.nan, 0.0, 0.0))
  with pytest.raises(trip.TripError, match="start_noise"):
    trip.TripConfig(start_noise=(0.1, -1.0, 0.0))


@pytest.mark.slow
def test_riser_zero_stops_by_the_map(flat_run):
  t, ev, report = flat_run
  assert ev["stop_source"] == "map"
  assert "lidar_first_seen_m" not in ev
  assert abs(ev["walk_start_x"] - ev["walk_start_target_x"]) <= WALK_START_TOL
  assert report["transitions"]["to_walk"]["within_bounds"]
  assert np.all(t.goal_offset() <= GOAL_TOL)


def test_detect_stairs_on_a_synthetic_scan():
  # One scanner 0.5 m above a floor that ends 1.2 m ahead (a drop of 0.3 m)
  # and, for the ascent case, a wall-like riser face at 1.5 m.
  dirs = trip.scan_directions(0.5)
  origin = np.array([0.0, 0.0, 0.5])
  down = dirs[:, 2] < 0
  t_floor = np.where(down, 0.5 / np.maximum(-dirs[:, 2], 1e-9), np.inf)
  x_floor = dirs[:, 0] * t_floor
  # Descent: beyond x = 1.2 the rays fall to z = -0.3.
  t_low = np.where(down, 0.8 / np.maximum(-dirs[:, 2], 1e-9), np.inf)
  dist = np.where(x_floor <= 1.2, t_floor, t_low)
  dist = np.where(dist <= 3.5, dist, np.inf)
  scan = trip.Scan(origin[None], dirs[None], dist[None], 3.5)
  got = trip.detect_stairs(scan, origin, (1.0, 0.0), up=False)
  assert got is not None and 1.15 <= got <= 1.2
  assert trip.detect_stairs(scan, origin, (1.0, 0.0), up=True) is None
  # Ascent: a riser face at x = 1.5 (rays ahead of it hit the face).
  fwd = dirs[:, 0] > 0
  t_face = np.where(fwd, 1.5 / np.maximum(dirs[:, 0], 1e-9), np.inf)
  dist = np.where(down & (x_floor < 1.5), t_floor, t_face)
  dist = np.where(dist <= 3.5, dist, np.inf)
  scan = trip.Scan(origin[None], dirs[None], dist[None], 3.5)
  got = trip.detect_stairs(scan, origin, (1.0, 0.0), up=True)
  assert got == pytest.approx(1.5, abs=1e-6)
  # Flat floor everywhere: nothing either way.
  dist = np.where(t_floor <= 3.5, t_floor, np.inf)
  scan = trip.Scan(origin[None], dirs[None], dist[None], 3.5)
  assert trip.detect_stairs(scan, origin, (1.0, 0.0), up=True) is None
  assert trip.detect_stairs(scan, origin, (1.0, 0.0), up=False) is None


# ---------------------------------------------------------------------------
# End to end through the command line, open-loop TG (a zero policy)
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def zero_policy(tmp_path_factory):
  """An exported ascent policy whose deterministic action is exactly 0."""
  cfg = config_lib.base_config("ascent")
  cfg.ppo.policy_hidden_layer_sizes = (8,)
  cfg.ppo.value_hidden_layer_sizes = (8,)
  return export_zero_policy(cfg, tmp_path_factory.mktemp("zero") / "policy")


@pytest.fixture(scope="module")
def cli_trip(zero_policy, tmp_path_factory):
  out = tmp_path_factory.mktemp("trip")
  code = trip.main(["--task", "ascent", "--policy", str(zero_policy),
                    "--out", str(out), "--riser", "0",
                    "--climb-goal-index", "1", "--fps", "2"])
  return code, out, json.loads((out / "report.json").read_text())


@pytest.mark.slow
def test_cli_runs_every_phase_and_writes_report_and_video(cli_trip):
  code, out, report = cli_trip
  assert report["success"], report["failure"]
  assert code == 0
  assert report["phases_run"] == list(trip.PHASES)
  assert (out / "trip.mp4").stat().st_size > 10_000
  assert report["time_s"] == pytest.approx(
      sum(p["duration_s"] for p in report["phases"].values()), abs=0.01)
  for name in trip.PHASES:
    p = report["phases"][name]
    assert p["duration_s"] > 0
    for key in ("energy_J", "energy_per_m_J", "passenger_acc_z_rms",
                "passenger_acc_z_freq_hz", "seat_pitch_peak_deg"):
      assert key in p
  assert set(report["modes"]) == {"wheels", "walking", "transitions"}
  # Walking (the open-loop TG) costs far more per metre than rolling.
  modes = report["modes"]
  assert modes["walking"]["energy_per_m_J"] > 10 * modes["wheels"][
      "energy_per_m_J"]
  assert report["transitions"]["to_wheel"]["within_bounds"]


@pytest.mark.slow
def test_cli_rejects_a_missing_policy_or_the_wrong_task(zero_policy,
                                                         tmp_path, capsys):
  with pytest.raises(SystemExit) as e:
    trip.main(["--task", "ascent", "--policy", str(tmp_path / "nothing"),
               "--out", str(tmp_path)])
  assert e.value.code == 2
  assert "does not exist" in capsys.readouterr().err
  with pytest.raises(SystemExit) as e:
    trip.main(["--task", "descent", "--policy", str(zero_policy),
               "--out", str(tmp_path)])
  assert e.value.code == 2
  assert "trained for 'ascent'" in capsys.readouterr().err


@pytest.fixture(scope="module")
def cli_descent(tmp_path_factory):
  """The descent trip through the CLI: a zero descent policy, riser 0."""
  cfg = config_lib.base_config("descent")
  cfg.ppo.policy_hidden_layer_sizes = (8,)
  cfg.ppo.value_hidden_layer_sizes = (8,)
  policy = export_zero_policy(cfg, tmp_path_factory.mktemp("zero_descent")
                              / "policy")
  out = tmp_path_factory.mktemp("trip_descent")
  code = trip.main(["--task", "descent", "--policy", str(policy),
                    "--out", str(out), "--riser", "0",
                    "--climb-goal-index", "1", "--no-video"])
  return code, out, json.loads((out / "report.json").read_text())


@pytest.mark.slow
def test_cli_descent_runs_every_phase_backwards(cli_descent):
  code, out, report = cli_descent
  assert report["success"], report["failure"]
  assert code == 0 and report["task"] == "descent"
  assert report["phases_run"] == list(trip.PHASES)
  assert sorted(p.name for p in out.iterdir()) == ["report.json"]  # no video
  # Descent ends on the floor, behind (-x of) where the climb began.
  assert report["goal_xy"][0] < report["events"]["walk_start_x"]
  assert report["final_xy"][0] == pytest.approx(report["goal_xy"][0],
                                                abs=GOAL_TOL)
  assert report["phases"]["climb"]["duration_s"] > 0


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv, message",
    [
        (["--mass", "-5"], "mass=-5.0 kg: give a passenger mass in (0, 200]"),
        (["--mass", "nan"], "mass=nan kg"),
        (["--mass", "inf"], "mass=inf kg"),
        (["--riser", "nan"], "riser=nan: must be a finite number"),
        (["--fps", "-1"], "fps=-1.0"),
        (["--climb-goal-index", "-1"], "climb_goal_index=-1"),
        (["--climb-goal-index", "99"], "climb_goal_index must lie in"),
        (["--set", "chair.suspension.fore_aft"],
         "--set 'chair.suspension.fore_aft': give KEY=VALUE"),
        (["--set", "chair.suspension.fore_aft=1"],
         "unknown config key 'env.chair.suspension.fore_aft'"),
        (["--stairs", "flat"], "a flat floor has no stairs to find"),
        (["--stairs", "l_shaped", "--riser", "0.4", "--no-video"],
         "above the legs' reach"),
        (["--stairs", "atrium"], "unknown scene 'atrium'"),
        (["--stairs", "steep_20", "--riser", "0.4", "--no-video"],
         "above the legs' reach"),
    ],
)
def test_cli_bad_numbers_are_one_line(zero_policy, tmp_path, capsys, argv,
                                      message):
  with pytest.raises(SystemExit) as e:
    trip.main(["--task", "ascent", "--policy", str(zero_policy),
               "--out", str(tmp_path / "out"), *argv])
  err = capsys.readouterr().err.strip()
  assert e.value.code == 2 and message in err and "\n" not in err, err
  assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_cli_does_not_call_its_own_errors_bad_input(zero_policy, tmp_path,
                                                     monkeypatch):
  def broken(*args, **kw):
    raise ValueError("an internal error")

  monkeypatch.setattr(trip, "run", broken)
  with pytest.raises(ValueError, match="an internal error"):
    trip.main(["--task", "ascent", "--policy", str(zero_policy),
               "--out", str(tmp_path), "--no-video"])


def test_a_policy_trained_on_a_mix_trips_on_the_trips_staircase():
  base = config_lib.load_preset("ascent_stairs").env
  base.curriculum.by_stairs = True
  c = trip.env_config("ascent", trip.named_trip_spec("l_shaped"), base)
  assert tuple(c.mix.stairs) == () and not c.curriculum.by_stairs
  assert c.stairs.kind == "l_shaped"


def test_the_climb_is_judged_as_the_evaluator_judges():
  """A forbidden touch ends the trip's climb whatever training allowed: the
  walls of a turning staircase are no MuJoCo contacts, so without it a
  climb could walk through them."""
  base = config_lib.load_preset("ascent").env
  base.termination.touch = False  # as the shaped presets train
  for name in ("straight", "spiral_12"):
    c = trip.env_config("ascent", trip.named_trip_spec(name), base)
    assert c.termination.touch
