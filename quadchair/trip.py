"""The whole trip in CPU MuJoCo: drive, find the stairs, climb, drive on.

  python -m quadchair.trip --task ascent --policy models/policies/ascent \\
      --out runs/trip_ascent [--seed 0] [--mass 57] [--stairs straight] \\
      [--riser 0.12] \\
      [--climb-goal-index I] [--fps 10] [--no-video] [--set KEY=VALUE ...]
      [--no-card-settings]

writes OUT/report.json and OUT/trip.mp4; exits 0 when the trip reached its
goal, 1 when it did not, 2 on bad input. An exported policy runs with its
model card's env settings (eval.json's `eval_override`), as the evaluator
does; --set wins over them, --no-card-settings leaves them out.

Scene (`trip_spec`): a corridor, the paper's straight staircase, its landing
and a second corridor on the landing; the env's StairSpec with a longer
floor before the first riser and a longer landing. `--stairs` names another
(`named_trip_spec`): a straight or L-shaped one gets the same 8 m floor and
landing, a spiral keeps its own (a walled drum). Ascent
starts on the lower floor and ends on the landing; descent the other way
round. The plan (`Course`) is two straight lanes from stairs.lanes: the
approach to the stairs (through the stair policy's start, along its
heading) and the departure from them (through the climb's goal, along the
flight just left: the L's second flight, the spiral's tangent there); on
the straight staircase both are the x axis. The robot faces up the flight
on both: descent drives and walks backwards, the seat turned to face the
travel direction (the reference's descent, unity_reference.md 2). Between
the lanes the climb turns with the env's direction field. A spiral leaves
next to no room to drive: along its tangents the floor ends under the
landing's slabs 0.94 m behind the stair policy's start and the landing
0.71 m past the climb's goal (spiral_12), both within the trip's 1 m
margin, so both ways the trip starts at its wheeled stop (the descent's
held WHEEL_CLEARANCE from the top edge, its walk starting 0.17 m farther
up the landing than the policy's start) and ends in the climb's goal.

Phases, in order (`PHASES`), each a public method of `Trip`:
  drive       on wheels (wheeled.SwerveDrive) along the approach at CRUISE.
              The two side LiDARs scan the floor in their sagittal planes
              (`lidar_scan`, `detect_stairs`); from the first riser's face
              (ascent) or from the gap past the top edge (descent, where
              rays that should hit a level floor return nothing or hit
              lower) the robot brakes to a stop where the walking transition
              will leave it at the stair policy's start (2 m before the first
              riser, 1.8 m onto the landing). Without a LiDAR detection (a
              staircase of riser 0) it stops where the map puts the stairs;
              the report says which it used (events.stop_source).
  to_walk     wheeled posture -> walking stance (wheeled.wheel_to_walk).
  climb       the stair policy in the env's own control loop until the env's
              goal (success: standing in the goal region, quadchair.arrival)
              or a fall or its time limit. The loop is
              `cpu_sim.CpuSim.step`'s, written out here (`Climber`) so every
              physics step is recorded and the episode starts from the
              robot's actual state instead of a reset.
  settle      the TG amplitude ramps to zero, the feet come to the stance.
  to_wheel    walking stance -> wheeled posture (wheeled.walk_to_wheel).
  drive_goal  on wheels along the departure to the trip goal, braking to a
              stop inside it.

A safety supervisor (quadchair.supervisor) watches the trip: no
transformation with the toes on different stair levels, and after each
decision of the climb the trunk's and seat's attitude against bounds from
ISO 7176 and the paper; a rule that acts stops the gait (the legs hold)
and ends the trip, and report.json's `supervisor` says which rule, what it
measured and the bound.

Localisation is the simulator's trunk pose (the env's navigation does the
same); only the stair detection uses the LiDAR.

report.json: per phase, duration (s), distance (m, the trunk's path in the
plane), energy (J: the integral of sum |tau qdot| over the 28 actuated
joints -- 12 walking, 4 steering, 4 wheel, 8 chair -- with tau the servo
torque = actuator force + the servo's damping, which the MJCF models as
joint damping; `energy_positive_J` integrates only tau qdot > 0,
`energy_by_group_J` splits it into legs / steering / wheels / chair),
energy per metre, passenger vertical acceleration RMS (m/s^2, gravity
removed) and its dominant frequency (Hz) from the `passenger_acc`
accelerometer, seat pitch and roll peak and RMS (deg), the seat's
ISO 2631-1 comfort measures (`seat_*`, quadchair.comfort.summary: weighted
a_w per axis, vector sums, MTVV, VDV, crest factors, Annex C band; the
filters run over the whole recording, `Recorder.weigh`); the same per mode
(`modes`: wheels = drive + drive_goal, walking = climb, transitions = the
rest); the transitions' peak trunk roll/pitch, seat pitch and legs in
contact against wheeled's bounds; overall success, time and the failure
reason. Positions in `events` (`*_x`, m) lie along the lane of their phase
(stop and walk start on the approach, climb end on the departure); the
goal offset is along and across the departure.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

import argparse  # pylint: disable=g-import-not-at-top,wrong-import-position
import copy  # pylint: disable=wrong-import-position
import dataclasses  # pylint: disable=wrong-import-position
import json  # pylint: disable=wrong-import-position
import math  # pylint: disable=wrong-import-position
import pathlib  # pylint: disable=wrong-import-position
from typing import Callable  # pylint: disable=wrong-import-position

import jax  # pylint: disable=wrong-import-position
import jax.numpy as jp  # pylint: disable=wrong-import-position
import ml_collections  # pylint: disable=wrong-import-position
import mujoco  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position

from quadchair import chair  # pylint: disable=wrong-import-position
from quadchair import config as config_lib  # pylint: disable=wrong-import-position
from quadchair import comfort  # pylint: disable=wrong-import-position
from quadchair import constants  # pylint: disable=wrong-import-position
from quadchair import cpu_sim  # pylint: disable=wrong-import-position
from quadchair import curriculum  # pylint: disable=wrong-import-position
from quadchair import env as env_lib  # pylint: disable=wrong-import-position
from quadchair import evaluate  # pylint: disable=wrong-import-position
from quadchair import gait  # pylint: disable=wrong-import-position
from quadchair import kinematics  # pylint: disable=wrong-import-position
from quadchair import scene  # pylint: disable=wrong-import-position
from quadchair import stairs  # pylint: disable=wrong-import-position
from quadchair import sensors  # pylint: disable=wrong-import-position
from quadchair import supervisor  # pylint: disable=wrong-import-position
from quadchair import suspension  # pylint: disable=wrong-import-position
from quadchair import wheeled  # pylint: disable=wrong-import-position

# What ends or passes a trip, numbered: raise it with each change to the
# rules, so that experiments/trips.py reruns the trips it had kept (2: the
# climb ends on a forbidden touch, as the evaluator judges it).
RULES = 2
PHASES = ("drive", "to_walk", "climb", "settle", "to_wheel", "drive_goal")
MODES = {
    "wheels": ("drive", "drive_goal"),
    "walking": ("climb",),
    "transitions": ("to_walk", "settle", "to_wheel"),
}
G = 9.81  # m/s^2
CRUISE = 1.0  # m/s on wheels
BRAKE = 0.8  # m/s^2, planned deceleration to a stop
STOP_TOL = 0.005  # m, a stop this close to its target is done
LANE_GAIN = 1.0  # 1/s, lateral offset -> sideways speed
HEADING_GAIN = 1.5  # 1/s, heading error -> yaw rate
START_SETTLE_S = 1.0  # s on the wheels before the trip (not recorded)
SCAN_PERIOD = 0.1  # s between stair scans while driving
SCAN_STEP_DEG = 0.25  # deg between the stair finder's rays
SCAN_AZIMUTH_DEG = (185.0, 355.0)  # rear-down .. forward-down, sagittal
SCAN_RANGE = 3.5  # m, the LiDAR clip of the reference (sensors.lidar_config)
STEP_THRESHOLD = 0.04  # m, a hit this far above/below the floor is a step
NEAR_M = 0.8  # m, hits this close (along travel) define the floor level
AHEAD_M = 0.3  # m, stairs are looked for beyond this (along travel)
RANGE_MARGIN = 0.2  # m, rays expected to hit within range minus this
MAP_MARGIN = 0.2  # m, map fallback begins this before the braking point
# m, a wheeled stop keeps its nearest wheel contact this far from the
# stairs' start (more than the LiDAR's error at a slanted edge, 8 cm on
# the spiral's)
WHEEL_CLEARANCE = 0.15
# s, TG amplitude ramp-down after the climb (stepping to a stop), from the
# env's arrival fade: the climb now ends standing in the goal (issue 29),
# the fade near 0; before, the ascent policy arrived at 1-2 m/s and a 1 s
# ramp from full amplitude tipped it over
# (experiments/archive/trips_settle_1s.md).
SETTLE_S = 2.0
REST_S = 0.5  # s of stillness after each transition
STOP_HOLD_S = 1.0  # s the legs hold their targets after a supervisor stop
STILL_SPEED = 0.05  # m/s, trunk speed below which the robot is at rest
STILL_S = 0.5  # s, at rest this long without a break counts as still
STILL_MAX_S = 6.0  # s, longest wait for rest after the climb
PLANT_SPEED = 0.02  # m/s, a toe without contact is lowered this fast
PLANT_MAX_S = 1.0  # s, at most (2 cm)
PLANT_LOAD = 100.0  # N, a planted toe carries at least this
MAX_TILT = math.radians(45.0)  # rad, a fall on wheels (the env's limit)
GOAL_HALF = 0.5  # m, the trip goal is a 1 m x 1 m square (the paper's)
DRIVE_MAX_S = 120.0  # s, a drive that has not stopped by then fails
Policy = Callable[[dict], np.ndarray]


def trip_spec(riser: float = 0.12, floor_length: float = 8.0,
              landing_length: float = 8.0, **kw) -> stairs.StairSpec:
  """The paper's staircase between a corridor and a long landing."""
  return stairs.StairSpec(riser=riser, floor_length=floor_length,
                          landing_length=landing_length, **kw)


class TripError(ValueError):
  """Bad trip input (task, passenger, policy...); says what to change."""


def named_trip_spec(name: str, riser: float | None = None
                    ) -> stairs.StairSpec:
  """A named staircase (stairs.SCENES) at its own riser unless `riser` (m);
  a straight or L-shaped one between the trip's corridor and long landing
  (a spiral's floor and landing are its own)."""
  spec = stairs.scene_spec(name)
  if spec.kind == "flat":
    raise TripError(
        f"--stairs {name}: a flat floor has no stairs to find; for a trip"
        " without risers use --stairs straight --riser 0")
  fields = {k: v for k, v in vars(spec).items()
            if k not in ("floor_length", "landing_length")}
  if riser is not None:
    fields["riser"] = riser
    fields["max_riser"] = max(spec.max_riser, riser)
  return trip_spec(**fields)


@dataclasses.dataclass(frozen=True)
class TripConfig:
  """What to run. Lengths in m, mass in kg; checked on construction."""

  task: str = "ascent"
  spec: stairs.StairSpec = dataclasses.field(default_factory=trip_spec)
  mass: float = 57.0
  seed: int = 0
  margin: float = 1.0  # start and goal this far from the corridor ends
  climb_goal_index: int | None = None  # env goal; None = the full 7 m
  # Start drawn from the seed, uniform within +-these (m, m, deg) of the
  # nominal start on the corridor's centre line; 0 = the nominal start.
  start_noise: tuple = (0.0, 0.0, 0.0)
  settle_s: float = SETTLE_S  # s, the post-climb TG ramp-down
  # (dotted key under env, raw value) pairs set on the policy's trained env
  # config, as the evaluator's --eval-override (a card's `eval_override`):
  # what the policy does not command, such as the chair's controllers.
  env_overrides: tuple = ()
  fps: float = 10.0  # video frames per simulated second; 0 = no video
  width: int = 480
  height: int = 360

  def __post_init__(self):
    if self.task not in ("ascent", "descent"):
      raise TripError(f"task {self.task!r}: use ascent or descent")
    if not (math.isfinite(self.mass) and 0 < self.mass <= 200):
      raise TripError(
          f"mass={self.mass} kg: give a passenger mass in (0, 200] kg")
    if not (math.isfinite(self.fps) and self.fps >= 0):
      raise TripError(f"fps={self.fps}: give video frames per second >= 0")
    if not (math.isfinite(self.settle_s) and self.settle_s > 0):
      raise TripError(f"settle_s={self.settle_s}: give a ramp-down > 0 s")
    if len(self.start_noise) != 3 or not all(
        math.isfinite(v) and v >= 0 for v in self.start_noise):
      raise TripError(
          f"start_noise={self.start_noise}: give (x m, y m, yaw deg) >= 0")
    if self.climb_goal_index is not None and self.climb_goal_index < 0:
      raise TripError(
          f"climb_goal_index={self.climb_goal_index}: must be >= 0")


def env_config(task: str, spec: stairs.StairSpec, base=None,
               overrides=()):
  """The stair env's config on the trip scene; `base` = a trained env's
  (fields added since it was trained take their defaults), `overrides`
  (dotted key under env, raw value) pairs set on it."""
  c = env_lib.default_config(task if base is None else base.task)
  if base is not None:
    c.update(base.to_dict())
  if overrides:
    try:
      c = config_lib.apply_overrides(
          ml_collections.ConfigDict({"env": c.to_dict()}),
          [(f"env.{k}", v) for k, v in overrides]).env
    except config_lib.ConfigError as e:
      raise TripError(str(e)) from None
  if c.task != task:
    raise TripError(
        f"the policy was trained for {c.task!r}, not {task!r}: run the trip"
        f" with --task {c.task}"
    )
  # As the evaluator judges: a trunk, chair or passenger touch, or a leg on
  # a wall, ends the climb (the walls are no MuJoCo contacts).
  c.termination.touch = True
  # One staircase, the trip's, whatever mix the policy was trained on.
  c.mix.stairs = ()
  c.mix.weights = ()
  c.curriculum.by_stairs = False
  c.stairs = ml_collections.ConfigDict(dict(vars(spec)))
  c.stairs.max_riser = max(c.stairs.max_riser,
                           curriculum.max_riser(c.curriculum)
                           + c.curriculum.top_riser_jitter)
  try:
    env_lib.check_config(c)
  except ValueError as e:
    raise TripError(str(e)) from None
  return c


# ---------------------------------------------------------------------------
# Stair detection
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Scan:
  """One sweep of both LiDARs (world frame)."""

  origins: np.ndarray  # (2, 3) [right, left] scanner positions
  dirs: np.ndarray  # (2, N, 3) unit ray directions
  dist: np.ndarray  # (2, N) m; inf where nothing is hit within range
  max_range: float

  def points(self) -> np.ndarray:
    """(2, N, 3) hit points (nan where nothing was hit)."""
    d = np.where(np.isfinite(self.dist), self.dist, np.nan)
    return self.origins[:, None, :] + self.dirs * d[..., None]


def scan_directions(step_deg: float = SCAN_STEP_DEG) -> np.ndarray:
  """(N, 3) trunk-frame rays of the stair finder: one sagittal fan.

  The scanners are hemispherical (RS-Bpearl class); the policy reads only a
  sparse fan of them (sensors.lidar_config), the stair finder their layer
  in the sagittal plane from 5 deg below the rearward horizon, through
  straight down, to 5 deg below the forward horizon.
  """
  lo, hi = SCAN_AZIMUTH_DEG
  az = np.radians(np.arange(lo, hi + 1e-9, step_deg))
  return np.stack([np.cos(az), np.zeros_like(az), np.sin(az)], axis=-1)


def lidar_scan(model, data, ids, body_dirs=None,
               max_range: float = SCAN_RANGE) -> Scan:
  """Casts the stair finder's rays from both LiDAR sites (scene geoms)."""
  body_dirs = scan_directions() if body_dirs is None else body_dirs
  rot = data.xmat[ids.trunk].reshape(3, 3)
  dirs = body_dirs @ rot.T
  n = len(dirs)
  group = np.array(
      [int(g == constants.SCENE_GEOM_GROUP) for g in range(6)], np.uint8)
  origins = np.stack([data.site_xpos[s] for s in ids.lidar_sites])
  dist = np.empty((2, n))
  geomid = np.empty(n, np.int32)
  for s in range(2):
    mujoco.mj_multiRay(model, data, origins[s], dirs.reshape(-1), group, 1,
                       -1, geomid, dist[s], None, n, max_range)
  dist = np.where((dist < 0) | (dist > max_range), np.inf, dist)
  return Scan(origins, np.broadcast_to(dirs, (2, n, 3)).copy(), dist,
              max_range)


def detect_stairs(scan: Scan, origin, direction, up: bool):
  """Distance (m) ahead of `origin` along `direction` to the stairs, or None.

  Args:
    scan: a LiDAR sweep.
    origin: (3,) trunk position (world).
    direction: (2,) unit travel direction in the plane.
    up: True for a riser ahead (ascent), False for a drop (descent).

  The floor level is the median height of the hits within NEAR_M of the
  trunk. Ascent: the nearest hit more than STEP_THRESHOLD above it (the
  first riser's face). Descent: the rays pointing ahead and down, taken in
  the order in which they would meet a level floor; the first one that
  should hit the floor within range but returns nothing or hits more than
  STEP_THRESHOLD below it looks past the edge, which lies beyond the last
  level hit before it: that hit's distance is returned (the safe side,
  short by at most the spacing of the rays' footprints there).
  """
  direction = np.asarray(direction, float)
  origin = np.asarray(origin, float)
  pts = scan.points()
  hit = np.isfinite(scan.dist)
  along = np.where(hit, (pts[..., :2] - origin[:2]) @ direction, np.nan)
  near = hit & (np.abs(np.nan_to_num(along, nan=1e9)) < NEAR_M)
  if not np.any(near):
    return None
  floor = float(np.median(pts[near][:, 2]))
  rise = pts[..., 2] - floor
  if up:
    step = hit & (np.nan_to_num(along) > AHEAD_M) & (
        np.nan_to_num(rise) > STEP_THRESHOLD)
    return float(np.min(along[step])) if np.any(step) else None
  best = None
  for s in range(scan.dirs.shape[0]):
    v = scan.dirs[s]
    ahead = v[:, :2] @ direction
    height = scan.origins[s, 2] - floor
    ok = (ahead > 1e-6) & (v[:, 2] < -1e-6)
    expect = np.where(ok, height / np.maximum(-v[:, 2], 1e-9), np.inf)
    ok &= expect <= scan.max_range - RANGE_MARGIN
    start = (scan.origins[s, :2] - origin[:2]) @ direction
    order = np.argsort(np.where(ok, start + expect * ahead, np.inf))
    last = None
    for i in order[:int(np.sum(ok))]:
      if hit[s, i] and abs(rise[s, i]) <= STEP_THRESHOLD:
        last = float(along[s, i])
      elif not hit[s, i] or rise[s, i] < -STEP_THRESHOLD:
        if last is not None and last > AHEAD_M:
          best = last if best is None else min(best, last)
        break
  return best


# ---------------------------------------------------------------------------
# Recording
# ---------------------------------------------------------------------------


def dominant_frequency(signal, dt: float, fmin: float = 0.5,
                       fmax: float = 20.0):
  """Frequency (Hz) of the largest spectral peak in [fmin, fmax], or None.

  None when the record is shorter than two periods of `fmin` or the signal
  is flat (standard deviation under 1e-3).
  """
  x = np.asarray(signal, float)
  if len(x) * dt < 2.0 / fmin or np.std(x) < 1e-3:
    return None
  x = (x - x.mean()) * np.hanning(len(x))
  spec = np.abs(np.fft.rfft(x))
  freq = np.fft.rfftfreq(len(x), dt)
  band = (freq >= fmin) & (freq <= fmax)
  return float(freq[band][np.argmax(spec[band])])


_SAMPLE_KEYS = ("power", "power_pos", "power_groups", "xy", "acc_z",
                "seat_pitch", "seat_roll", "seat_acc", "time")
# Actuator groups of the energy split (scene.Ids fields).
GROUPS = ("legs", "steering", "wheels", "chair")


def actuator_groups(ids) -> dict[str, np.ndarray]:
  """Actuator ids per GROUPS entry: legs = hip ab/ad, hip pitch, knee."""
  return {
      "legs": ids.leg_act[:, [0, 1, 3]].reshape(-1),
      "steering": ids.leg_act[:, 2],
      "wheels": np.asarray(ids.wheel_act),
      "chair": np.asarray(ids.chair_act),
  }


def summarize(samples: dict, dt: float) -> dict:
  """Metrics of one stretch of recorded physics steps (see module doc)."""
  n = len(samples["power"])
  if n == 0:
    return {"duration_s": 0.0}
  xy = np.asarray(samples["xy"])
  dist = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=-1)))
  energy = float(np.sum(samples["power"]) * dt)
  acc = np.asarray(samples["acc_z"])
  groups = np.sum(np.asarray(samples["power_groups"]), axis=0) * dt
  tilt = comfort.tilt(samples["seat_roll"], samples["seat_pitch"])
  return {
      "duration_s": n * dt,
      "distance_m": dist,
      "energy_J": energy,
      "energy_positive_J": float(np.sum(samples["power_pos"]) * dt),
      "energy_by_group_J": dict(zip(GROUPS, map(float, groups))),
      "energy_per_m_J": energy / dist if dist > 0.05 else None,
      "passenger_acc_z_rms": float(np.sqrt(np.mean(acc**2))),
      "passenger_acc_z_freq_hz": dominant_frequency(acc, dt),
      **{f"seat_{k}": v for k, v in tilt.items()},
      **_seat_comfort(samples, dt),
  }


def _seat_comfort(samples: dict, dt: float) -> dict:
  """ISO 2631-1 measures of a stretch weighted by `Recorder.weigh`."""
  if "seat_aw" not in samples:
    return {}
  aw = np.reshape(np.asarray(samples["seat_aw"], float), (-1, 3))
  if np.isnan(aw).any():
    return {"seat_comfort_error": (
        "not weighted: part of this stretch lies in a run of consecutive"
        " physics steps shorter than"
        f" {comfort.MIN_DURATION_S:g} s or with non-finite samples")}
  running = np.reshape(np.asarray(samples["seat_arun"], float), (-1, 3))
  found = comfort.summary(aw, running, 1.0 / dt)
  return {f"seat_{k}": v for k, v in found.items()}


class Recorder:
  """Steps the physics and records what the report needs, per phase.

  It writes no control: the trip's own phases and the stair policy's
  controller each set every actuator before a step (the climb's seat is the
  env's, active where the config says so).
  """

  def __init__(self, model, data, ids, fps=0.0, width=480, height=360):
    self.model, self.data, self.ids = model, data, ids
    self.dt = model.opt.timestep
    self._acc_adr = model.sensor_adr[model.sensor("passenger_acc").id]
    self._acc_site = model.site(constants.PASSENGER_SITE).id
    self._seat = comfort.SeatProbe(model)
    comfort.check_rate(1.0 / self.dt)  # ComfortError, a ValueError
    self._act_dof = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    self._groups = [actuator_groups(ids)[g] for g in GROUPS]
    self.phase = None
    self.samples = {}
    self.frames = []
    self.time = 0.0
    self._fps = fps
    self._renderer = None
    if fps > 0:
      from quadchair import render  # pylint: disable=import-outside-toplevel

      self._renderer = render.Renderer(model, width, height)
      self._next_frame = 0.0

  def begin(self, phase: str):
    self.phase = phase
    self.samples[phase] = {k: [] for k in _SAMPLE_KEYS}

  def step(self):
    """One physics step, recorded; the controls are the caller's."""
    m, d = self.model, self.data
    mujoco.mj_step(m, d)
    self.time += self.dt
    s = self.samples[self.phase]
    tau = d.actuator_force + d.qfrc_damper[self._act_dof]
    p = tau * d.qvel[self._act_dof]
    s["power"].append(float(np.sum(np.abs(p))))
    s["power_groups"].append([float(np.sum(np.abs(p[g])))
                              for g in self._groups])
    s["power_pos"].append(float(np.sum(np.maximum(p, 0.0))))
    s["xy"].append(d.qpos[:2].copy())
    rot = d.site_xmat[self._acc_site].reshape(3, 3)
    acc = rot @ d.sensordata[self._acc_adr:self._acc_adr + 3]
    s["acc_z"].append(acc[2] - G)  # the accelerometer reads a - g
    roll, pitch = wheeled.roll_pitch(d.xmat[self.ids.seat_body])
    s["seat_pitch"].append(pitch)
    s["seat_roll"].append(roll)
    s["seat_acc"].append(self._seat.acceleration(d).tolist())
    s["time"].append(d.time)
    if self._renderer is not None and self.time >= self._next_frame:
      self.frames.append(self._renderer.frame(d))
      self._next_frame += 1.0 / self._fps

  def weigh(self):
    """Adds the seat's ISO 2631-1 weighting to every phase's samples.

    The filters run over each run of consecutive physics steps (in a trip
    the phases follow one another), so a phase starts from its
    predecessor's filter state, as an instrument on the seat would. A run
    shorter than comfort.MIN_DURATION_S is left unweighted (NaN).
    """
    phases = [p for p, s in self.samples.items() if s["time"]]
    if not phases:
      return
    acc = np.concatenate([self.samples[p]["seat_acc"] for p in phases])
    t = np.concatenate([self.samples[p]["time"] for p in phases])
    aw, running = np.full_like(acc, np.nan), np.full_like(acc, np.nan)
    breaks = np.flatnonzero(np.abs(np.diff(t) - self.dt) > 0.5 * self.dt)
    for run in np.split(np.arange(len(t)), breaks + 1):
      try:
        aw[run], running[run] = comfort.seat_weighted(acc[run], 1 / self.dt)
      except comfort.ComfortError:
        pass  # NaN: _seat_comfort says why
    cuts = np.cumsum([len(self.samples[p]["time"]) for p in phases])[:-1]
    for p, a, r in zip(phases, np.split(aw, cuts), np.split(running, cuts)):
      self.samples[p]["seat_aw"], self.samples[p]["seat_arun"] = (
          a.tolist(), r.tolist())

  def report(self) -> dict:
    self.weigh()
    return {p: summarize(s, self.dt) for p, s in self.samples.items()}

  def modes(self) -> dict:
    """The phases' samples pooled by mode (MODES)."""
    self.weigh()
    out = {}
    for mode, phases in MODES.items():
      runs = [self.samples[p] for p in phases if p in self.samples]
      if not runs:
        continue
      pooled = {k: sum((r[k] for r in runs), [])
                for k in _SAMPLE_KEYS + ("seat_aw", "seat_arun")
                if all(k in r for r in runs)}
      # Distances per run: no jump between the phases' end points.
      summary = summarize(pooled, self.dt)
      dist = sum(summarize(r, self.dt).get("distance_m", 0.0) for r in runs)
      summary["distance_m"] = dist
      summary["energy_per_m_J"] = (summary["energy_J"] / dist
                                   if dist > 0.05 else None)
      out[mode] = summary
    return out

  def close(self):
    if self._renderer is not None:
      self._renderer.close()
      self._renderer = None


# ---------------------------------------------------------------------------
# The climb: the env's control loop from the robot's current state
# ---------------------------------------------------------------------------


class Climber:
  """The env's control loop (`cpu_sim.Controller`) with every physics step
  recorded; the episode begins from the current MjData (`begin`) instead of
  a reset."""

  def __init__(self, env: env_lib.StairEnv):
    self.env = env
    self._ctl = cpu_sim.Controller(env)
    self.info = None

  def begin(self, rec: Recorder, rng, riser, goal_index, mass):
    """Episode info from the robot's state; returns the first observation."""
    cc = self.env.config.curriculum
    level = curriculum.num_levels(cc) - 1
    cur = curriculum.State(jp.int32(level), jp.int32(0), jp.int32(0))
    distance = curriculum.goal_distances(cc)[goal_index]
    readings = self._ctl.readings(rec.model, rec.data, rec.ids)._replace(
        toe_force=np.zeros((4, 3), np.float32))
    self.info = self._ctl.initial(rng, cur, self.env.arena.fixed(riser),
                                  jp.int32(goal_index), jp.float32(mass),
                                  jp.float32(distance), readings)
    return self._ctl.observe(self.info, readings)

  def step(self, rec: Recorder, action):
    """One policy decision; returns (obs, outcome, readings)."""
    obs, out, self.info, readings = self._ctl.decide(
        self.info, rec.model, rec.data, action, rec.step)
    return obs, out, readings


# ---------------------------------------------------------------------------
# The trip: its plan, its phases on wheels, its transforms, the state machine
# ---------------------------------------------------------------------------


class TripFailure(Exception):
  """A phase that could not complete; the message says which and why."""


def trunk_tilt(data, trunk: int) -> float:
  """The trunk's tilt from upright (rad)."""
  rot = data.xmat[trunk].reshape(3, 3)
  return math.acos(max(-1.0, min(1.0, rot[2, 2])))


@dataclasses.dataclass(frozen=True)
class Lane:
  """A lane's line in the plan: `heading` (rad, up the flight; the robot
  faces it) and `offset` (m, the line's distance across it from the world
  origin). Positions along it (`along`, m) are measured from the foot of
  the world origin's perpendicular, so on the straight staircase's x axis
  they are world x, bit for bit."""

  heading: float
  offset: float

  @classmethod
  def through(cls, pose: stairs.Pose2D) -> "Lane":
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return cls(pose.yaw, pose.x * -s + pose.y * c)

  @property
  def unit(self) -> np.ndarray:
    """(2,) unit vector along the heading."""
    return np.array([math.cos(self.heading), math.sin(self.heading)])

  @property
  def normal(self) -> np.ndarray:
    """(2,) unit vector across it, to the left."""
    return np.array([-math.sin(self.heading), math.cos(self.heading)])

  def along(self, xy) -> float:
    """Position (m) of plan point (or velocity) `xy` along the lane."""
    c, s = math.cos(self.heading), math.sin(self.heading)
    return float(xy[0] * c + xy[1] * s)

  def across(self, xy) -> float:
    """Signed offset (m) of plan point `xy` left of the lane's line."""
    c, s = math.cos(self.heading), math.sin(self.heading)
    return float(xy[0] * -s + xy[1] * c - self.offset)

  def point(self, x: float) -> tuple[float, float]:
    """The plan point at `x` along the lane (m)."""
    c, s = math.cos(self.heading), math.sin(self.heading)
    return (x * c - self.offset * s, x * s + self.offset * c)

  def yaw_error(self, yaw: float) -> float:
    """`yaw` (rad) less the heading, in [-pi, pi]."""
    return math.remainder(yaw - self.heading, 2 * math.pi)


@dataclasses.dataclass(frozen=True)
class Course:
  """The trip's plan: an approach lane to the stairs and a departure lane
  from them (stairs.lanes: the bottom lane for the ascent's approach, the
  top lane for its departure, the other way round for the descent). The
  robot faces each lane's heading, up the flight; the descent drives and
  walks backwards. Positions ("_x") are m along the lane they lie on:
  start, stairs, walk start and stop on the approach; climb goal and goal
  on the departure. On the straight staircase both lanes are the x axis.

  Where the floor or landing is too short for the trip's margin (the
  spiral's), the drive starts no nearer the stairs than its stop and the
  trip goal is no nearer than the climb's goal: the drive before the
  stairs, or the drive after them, shrinks to what the geometry allows
  (to nothing: the trip ends in the climb's goal).
  """

  travel: float  # +1 ascent, -1 descent (driven and walked backwards)
  approach: Lane
  departure: Lane
  start_x: float
  goal_x: float
  stair_x: float  # the stairs' start: first riser (ascent), top edge
  walk_start_x: float  # the stair policy's start, in the walking stance
  # Distance before stair_x of the wheeled stop from which the walking
  # transition (which moves the trunk by the walk shift) ends at
  # walk_start_x; at least the wheels' reach plus WHEEL_CLEARANCE, where
  # the walk then starts that much farther from the stairs (the spiral's
  # descent, whose policy start lies 0.71 m from the top edge).
  stop_standoff: float
  climb_goal_x: float  # the env's goal for the climb

  @classmethod
  def plan(cls, cfg: TripConfig, env: env_lib.StairEnv, goal_index: int,
           shift: float, reach: float) -> "Course":
    """`shift`: the walking transition's forward trunk travel (m);
    `reach`: the wheel contacts' farthest distance ahead of or behind the
    trunk (m)."""
    descent = cfg.task == "descent"
    travel = -1.0 if descent else 1.0
    built = env.arena.built
    lanes = stairs.lanes(built)
    on, off = ((lanes["top"], lanes["bottom"]) if descent
               else (lanes["bottom"], lanes["top"]))
    approach, departure = Lane.through(on.pose), Lane.through(off.pose)
    stair_x = approach.along(on.edge)
    walk = built.start(cfg.task)
    walk_start_x = approach.along((walk.x, walk.y))
    stop_standoff = max(abs(walk_start_x - stair_x) + travel * shift,
                        reach + WHEEL_CLEARANCE)
    stop_x = stair_x - travel * stop_standoff
    start_x = approach.along(on.end) + travel * cfg.margin
    if travel * (stop_x - start_x) < 0:
      start_x = stop_x
    climb_goal_x = departure.along(env.arena.goal_center(goal_index))
    goal_x = departure.along(off.end) - travel * cfg.margin
    if travel * (goal_x - climb_goal_x) < 0:
      goal_x = climb_goal_x
    return cls(travel=travel, approach=approach, departure=departure,
               start_x=start_x, goal_x=goal_x, stair_x=stair_x,
               walk_start_x=walk_start_x, stop_standoff=stop_standoff,
               climb_goal_x=climb_goal_x)

  def to_stairs(self, x: float) -> float:
    """From x to the stairs' start along the travel direction (m)."""
    return self.travel * (self.stair_x - x)

  def to_goal(self, x: float) -> float:
    return self.travel * (self.goal_x - x)

  def stop_target_x(self) -> float:
    return self.stair_x - self.travel * self.stop_standoff


class StairFinder:
  """The drive's target to the stairs: metres left before the stop (None
  keeps the current estimate), from the LiDAR where it sees the stairs,
  else from the map once within braking distance. Writes what it saw into
  `events`."""

  def __init__(self, model, data, ids, course: Course, events: dict):
    self.model, self.data, self.ids = model, data, ids
    self.course, self.events = course, events
    self._dirs = scan_directions()

  def __call__(self):
    d, ev, course = self.data, self.events, self.course
    lane = course.approach
    seen = detect_stairs(
        lidar_scan(self.model, d, self.ids, self._dirs),
        d.xpos[self.ids.trunk].copy(), course.travel * lane.unit,
        up=course.travel > 0)
    true = course.to_stairs(lane.along(d.xpos[self.ids.trunk]))
    if seen is not None:
      if "lidar_first_seen_m" not in ev:
        ev["lidar_first_seen_m"] = seen
        ev["lidar_first_seen_true_m"] = true
      ev["lidar_last_m"], ev["lidar_last_true_m"] = seen, true
      ev["stop_source"] = "lidar"
      return seen - course.stop_standoff
    if ev.get("stop_source") == "lidar":
      return None
    braking = course.stop_standoff + CRUISE**2 / (2 * BRAKE) + MAP_MARGIN
    if true > braking:
      return None
    ev["stop_source"] = "map"
    return true - course.stop_standoff


class Wheels:
  """The phases on wheels: cruise along a lane (its line, facing its
  heading), brake to a stop at a target, hold still. `step` is the trip's
  recorded physics step."""

  def __init__(self, model, data, ids, geom, rec: Recorder, step,
               travel: float):
    self.data, self.ids, self.geom = data, ids, geom
    self.rec, self.step, self.travel = rec, step, travel
    self._wheel_q, _ = wheeled.joint_addresses(model, constants.WHEEL_JOINTS)

  def lane_command(self, speed: float, lane: Lane) -> np.ndarray:
    """Body twist: `speed` along the lane's heading while holding its line
    and facing its heading."""
    d = self.data
    rot = d.xmat[self.ids.trunk].reshape(3, 3)
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    v_world = (speed * lane.unit
               - LANE_GAIN * lane.across(d.qpos[:2]) * lane.normal)
    c, s = math.cos(yaw), math.sin(yaw)
    v_body = np.array([c * v_world[0] + s * v_world[1],
                       -s * v_world[0] + c * v_world[1]])
    return np.array([v_body[0], v_body[1],
                     -HEADING_GAIN * lane.yaw_error(yaw)])

  def drive(self, target, lane: Lane):
    """Drives along `lane`; stops where the remaining distance reaches 0.

    `target()` is asked every SCAN_PERIOD: a float is a new estimate of the
    distance to go (m, signed), None keeps the current one (integrated
    with the trunk's speed), or cruising while there is none.
    """
    drive = wheeled.SwerveDrive(self.geom)
    d, dt = self.data, self.rec.dt
    next_scan, t, remaining = 0.0, 0.0, None
    while True:
      if t >= next_scan - 1e-9:
        new = target()
        remaining = remaining if new is None else new
        next_scan += SCAN_PERIOD
      if remaining is None:
        speed = CRUISE
      else:
        speed = min(CRUISE, math.sqrt(2 * BRAKE * max(remaining, 0.0)))
      # Braking from the actual speed at the drive's slew rate: start it
      # where the stop lands on the target.
      speed_along = lane.along(d.qvel[:2])
      coast = (speed_along**2) / (2 * wheeled.MAX_ACCEL[0])
      if remaining is not None and remaining <= max(STOP_TOL, coast):
        steer, w, parked = drive.park(dt)
      else:
        steer, w = drive.step(
            self.lane_command(self.travel * speed, lane), dt)
        parked = False
      wheeled.drive_targets(d, self.ids, self.geom, steer, w)
      self.step()
      if remaining is not None:
        remaining -= self.travel * lane.along(d.qvel[:2]) * dt
      t += dt
      if trunk_tilt(d, self.ids.trunk) > MAX_TILT:
        raise TripFailure(f"tipped over on wheels in {self.rec.phase}")
      if parked and np.linalg.norm(d.qvel[:2]) < 0.02:
        break
      if t > DRIVE_MAX_S:
        raise TripFailure(
            f"{self.rec.phase} did not stop within {DRIVE_MAX_S} s")
    self.hold(REST_S)

  def brake(self):
    """A control to call before each physics step that holds every wheel
    at the angle it has now."""
    d, q = self.data, self._wheel_q
    angles = d.qpos[q].copy()
    return lambda: wheeled.set_wheels(
        d, self.ids, wheeled.hold_speed(d.qpos[q], angles))

  def hold(self, seconds: float, legs=None):
    """Holds the current leg targets (or `legs`) and the wheels' angles."""
    brake = self.brake()
    for _ in range(int(round(seconds / self.rec.dt))):
      if legs is not None:
        wheeled.set_legs(self.data, self.ids, legs)
      brake()
      self.step()


def play_transition(model, data, ids, rec: Recorder, step,
                    contacts: wheeled.LegContacts, tr: wheeled.Transition,
                    chair_ramp) -> dict:
  """Plays a walk <-> wheel transition then REST_S at rest; returns its
  record: duration, peak trunk roll / pitch and seat pitch, legs in
  contact, and whether that kept wheeled's bounds."""
  player = wheeled.TransitionPlayer(model, data, ids, tr, chair_ramp)
  peak = np.zeros(3)
  min_legs = 4
  n = int(round(player.duration / rec.dt)) + 1
  for k in range(n + int(round(REST_S / rec.dt))):
    player.apply(min(k, n) * rec.dt)
    step()
    roll, pitch = wheeled.roll_pitch(data.xmat[ids.trunk])
    seat = wheeled.roll_pitch(data.xmat[ids.seat_body])[1]
    peak = np.maximum(peak, np.abs([roll, pitch, seat]))
    min_legs = min(min_legs, int(np.sum(contacts.legs(data))))
    if trunk_tilt(data, ids.trunk) > MAX_TILT:
      raise TripFailure(f"tipped over in {rec.phase}")
  return {
      "duration_s": n * rec.dt,
      "trunk_roll_peak_deg": math.degrees(peak[0]),
      "trunk_pitch_peak_deg": math.degrees(peak[1]),
      "seat_pitch_peak_deg": math.degrees(peak[2]),
      "min_legs_in_contact": min_legs,
      "within_bounds": bool(
          max(peak[0], peak[1]) <= wheeled.TRANSITION_MAX_TILT
          and peak[2] <= wheeled.TRANSITION_MAX_SEAT_PITCH
          and min_legs == 4),
  }


class Settler:
  """After the climb: the TG amplitude ramps to zero (stepping to a stop),
  the robot comes to rest, and any unloaded toe is lowered until it
  carries, so the walk-to-wheel transition starts on four planted toes."""

  def __init__(self, env: env_lib.StairEnv, data, ids, rec: Recorder, step,
               contacts: wheeled.LegContacts, travel: float):
    self.env, self.data, self.ids = env, data, ids
    self.rec, self.step, self.contacts = rec, step, contacts
    self.travel = travel
    c = env.config
    self._n_sub = int(round(c.tg_dt / c.sim_dt))

  def ramp_down(self, info, seconds: float) -> np.ndarray:
    """The TG from the climb's last state, its amplitude fading from the
    env's arrival fade (near 0 once the chair stands in the goal) to zero;
    returns the last leg targets (the stance's)."""
    env, d, c = self.env, self.data, self.env.config
    gp = gait.GaitParams.from_config(c.gait)
    phase = np.asarray(info["phase"])
    freq = np.asarray(info["frequency"])
    residuals = np.asarray(info["residuals"])
    twist = np.asarray(info["twist"])
    chair_now = d.ctrl[self.ids.chair_act].copy()
    fade = wheeled.Ramp(np.full(1, float(info["fade"])), np.zeros(1),
                        seconds)
    legs = None
    for k in range(int(round(seconds / c.tg_dt))):
      phase = np.asarray(gait.advance_phase(phase, freq, c.tg_dt))
      tg = np.asarray(gait.blend(phase, twist, self.travel, gp))
      feet = env.stance + fade((k + 1) * c.tg_dt)[0] * (tg + residuals)
      q = np.asarray(kinematics.inverse(feet, env.geometry)[0])
      legs = np.stack([q[:, 0], q[:, 1], np.zeros(4), q[:, 2]], axis=-1)
      wheeled.set_legs(d, self.ids, legs)
      wheeled.set_wheels(d, self.ids, np.zeros(4))
      wheeled.set_chair(d, self.ids, chair_now)
      for _ in range(self._n_sub):
        self.step()
    return legs

  def wait_for_rest(self):
    """Steps (feet planted) until the trunk has been at rest for STILL_S."""
    d = self.data
    still, need = 0, int(round(STILL_S / self.rec.dt))
    for _ in range(int(round(STILL_MAX_S / self.rec.dt))):
      at_rest = (np.linalg.norm(d.qvel[:3]) < STILL_SPEED
                 and np.linalg.norm(d.qvel[3:6]) < STILL_SPEED)
      still = still + 1 if at_rest else 0
      if still >= need:
        return
      self.step()
    raise TripFailure("the robot did not come to rest after the climb")

  def plant(self, model, legs: np.ndarray):
    """Lowers each toe that carries under PLANT_LOAD (four legs on a stiff
    trunk need not all carry) from the leg targets `legs`; returns the feet
    (trunk frame) and the leg targets that hold them."""
    d, c = self.data, self.env.config
    feet = self.env.stance.copy()
    for _ in range(int(round(PLANT_MAX_S / c.tg_dt))):
      loose = self.contacts.toe_load(model, d) < PLANT_LOAD
      if not np.any(loose):
        break
      feet[loose, 2] -= PLANT_SPEED * c.tg_dt
      legs = wheeled.walk_leg_angles(feet)
      wheeled.set_legs(d, self.ids, legs)
      for _ in range(self._n_sub):
        self.step()
    return feet, legs


class Guard:
  """The supervisor's rules (quadchair.supervisor) applied to this trip's
  robot: after each decision of the climb, and before each transformation.
  A rule that acts is kept (`verdict`), the legs hold their targets for
  STOP_HOLD_S where the gait was running, and TripFailure ends the trip."""

  def __init__(self, env: env_lib.StairEnv, data, riser: float,
               hold: Callable[[float], None]):
    self.env, self.data, self.riser, self._hold = env, data, riser, hold
    self.verdict = None
    self.peaks = {}  # deg, the climb's largest value of each bound

  def toe_ground(self, toe_pos) -> np.ndarray:
    """(4,) ground heights (m) under the toes."""
    toe = np.asarray(toe_pos, float)
    return self.env.arena.built.surface_height(toe[:, 0], toe[:, 1],
                                               self.riser)

  def after_decision(self, out, readings):
    """The attitude rules on one decision's outcome and readings."""
    pitch, roll = (float(a) for a in sensors.pitch_roll(
        np.asarray(readings.rot)))
    on_flight = supervisor.level_spread(
        self.toe_ground(readings.toe_pos)) > supervisor.LEVEL_TOLERANCE
    seat = float(out["seat_pitch"]) - self.env.config.chair.recline
    values = supervisor.attitude(pitch, roll, seat, on_flight)
    for k, v in values.items():
      self.peaks[k] = max(self.peaks.get(k, 0.0), v)
    self._act(supervisor.check_climb(values, "climb"), hold=True)

  def before_transform(self, phase: str):
    """The flight rule before `phase` changes the mode."""
    toes = self.data.xpos[list(self.env.ids.toe_bodies)]
    self._act(supervisor.may_transform(self.toe_ground(toes), phase))

  def _act(self, verdict, hold: bool = False):
    if verdict is None:
      return
    self.verdict = verdict
    if hold:
      self._hold(STOP_HOLD_S)
    raise TripFailure(verdict.message())

  def report(self) -> dict:
    return {
        "acted": (None if self.verdict is None
                  else dataclasses.asdict(self.verdict)),
        "bounds_deg": {b.name: b.limit_deg for b in supervisor.BOUNDS},
        "climb_peaks_deg": self.peaks,
    }


class Trip:
  """The state machine of one trip; `run()` returns the report dict.

  Each phase (PHASES) is a short public method over the parts above:
  `Wheels` + `StairFinder` (drive, drive_goal), `play_transition` (to_walk,
  to_wheel), `Climber` (climb), `Settler` (settle); `Guard` applies the
  supervisor's rules. Tests run some of them:
  `reset()` puts the robot on its wheels at the start; `place_walking(x)`
  stands it in the walking stance at x along a lane instead.
  """

  def __init__(self, cfg: TripConfig, policy: Policy | None = None,
               env_cfg=None):
    self.cfg = cfg
    self.policy = policy
    self.descent = cfg.task == "descent"
    env_cfg = env_config(cfg.task, cfg.spec, env_cfg, cfg.env_overrides)
    self.env = env_lib.StairEnv(env_cfg)
    self.model = copy.deepcopy(self.env.mj_model)
    self.data = mujoco.MjData(self.model)
    self.ids = self.env.ids
    self.geom = wheeled.WheelGeometry.from_model(self.model)
    self.contacts = wheeled.LegContacts(self.model)
    self._sprung = suspension.structure_mass(self.model, self.ids.seat_body,
                                             self.ids.passenger)
    # The horizontal slides' feed-forward state (suspension.follow_step):
    # the last trunk velocity (None: none yet) and the chair's low-passed
    # acceleration, m/s and m/s^2 in the world.
    self._trunk_vel, self._chair_acc = None, np.zeros(3)
    self.rec = Recorder(self.model, self.data, self.ids, cfg.fps, cfg.width,
                        cfg.height)
    last = len(curriculum.goal_distances(env_cfg.curriculum)) - 1
    self.goal_index = last if cfg.climb_goal_index is None else (
        cfg.climb_goal_index)
    if not 0 <= self.goal_index <= last:
      raise TripError(f"climb_goal_index must lie in [0, {last}]")
    self.riser = cfg.spec.riser
    self.course = Course.plan(
        cfg, self.env, self.goal_index,
        wheeled.walk_shift(self.geom, self.env.stance),
        float(np.max(np.abs(wheeled.contact_points(self.geom,
                                                   np.zeros(4))[:, 0]))))
    self.wheels = Wheels(self.model, self.data, self.ids, self.geom,
                         self.rec, self.step, self.course.travel)
    self.events = {}
    self.guard = Guard(self.env, self.data, self.riser, self.wheels.hold)
    self.transitions = {}
    self._climber = None
    self._walk_feet = None  # toes (trunk frame) when the climb has settled

  # -- the robot's state and the trip's own control -------------------------

  def step(self):
    """One recorded physics step under the trip's own control: the seat
    suspension's levelling force and its horizontal slides' force
    (where there are such) on whatever the phase has set."""
    self._level()
    self.rec.step()

  def _level(self):
    fb = chair.feedback(self.data, self.env.chair_plant)
    if len(self.ids.horizontal_act):
      self._chair_acc = suspension.follow_step(
          self.env.config.chair.suspension, fb.trunk_vel, self._trunk_vel,
          self._chair_acc, self.rec.dt, self._trunk_vel is not None, np)
      self._trunk_vel = np.array(fb.trunk_vel)
    suspension.set_leveling(self.model, self.data, self.ids, self._sprung,
                            fb.horizontal_axes, self._chair_acc)

  def floor_z(self, xy) -> float:
    """The stair surface's height (m) under plan point `xy`."""
    return float(self.env.arena.built.surface_height(*xy, self.riser))

  def ride_pose(self):
    return wheeled.chair_pose("ride", self.descent)

  def com_x(self) -> float:
    """The robot's centre of mass ahead of the trunk origin (m)."""
    return wheeled.com_x(self.model, self.data, self.ids.trunk)

  def trunk_x(self, lane: Lane | None = None) -> float:
    """The trunk's position (m) along `lane` (default: the approach)."""
    lane = self.course.approach if lane is None else lane
    return lane.along(self.data.xpos[self.ids.trunk])

  def _set_scene(self):
    m, d = self.model, self.data
    m.body_mass[:] = self.env.mj_model.body_mass
    m.body_inertia[:] = self.env.mj_model.body_inertia
    scene.set_passenger_mass(m, self.ids, self.cfg.mass)
    d.mocap_pos[:] = np.asarray(self.env.arena.mocap_pos(
        self.env.arena.fixed(self.riser), jp.int32(self.goal_index)))

  def _settle_unrecorded(self, seconds: float, before_step=None):
    m, d = self.model, self.data
    for _ in range(int(round(seconds / self.rec.dt))):
      if before_step is not None:
        before_step()
      self._level()
      mujoco.mj_step(m, d)
    d.time = 0.0

  def reset(self):
    """On the wheels at the start, at rest (the settling is not recorded)."""
    m, d = self.model, self.data
    noise = np.random.default_rng(self.cfg.seed).uniform(-1.0, 1.0, 3)
    dx, dy, dyaw = noise * np.asarray(self.cfg.start_noise)
    lane = self.course.approach
    on_lane = lane.point(self.course.start_x + dx)
    xy = np.asarray(on_lane) + dy * lane.normal
    wheeled.place_on_wheels(m, d, self.ids, self.geom, xy,
                            lane.heading + math.radians(dyaw),
                            self.floor_z(on_lane), self.descent)
    self._set_scene()
    mujoco.mj_forward(m, d)
    self._settle_unrecorded(START_SETTLE_S, self.wheels.brake())

  def place_walking(self, x: float, settle_s: float = START_SETTLE_S,
                    lane: Lane | None = None):
    """In the env's walking stance at `x` along `lane` (default: the
    approach), facing its heading, at rest."""
    m, d = self.model, self.data
    lane = self.course.approach if lane is None else lane
    xy = lane.point(x)
    self._walk_feet = None
    mujoco.mj_resetData(m, d)
    d.qpos[:] = np.asarray(self.env.start_qpos(
        jax.random.PRNGKey(0), self.env.arena.fixed(self.riser)))
    d.qpos[0], d.qpos[1] = xy
    d.qpos[2] = self.floor_z(xy) + self.env.stand_height
    d.qpos[3:7] = (math.cos(lane.heading / 2), 0.0, 0.0,
                   math.sin(lane.heading / 2))
    d.ctrl[:] = 0.0
    wheeled.set_legs(d, self.ids, wheeled.walk_leg_angles(self.env.stance))
    wheeled.set_chair(d, self.ids, self.ride_pose())
    self._set_scene()
    mujoco.mj_forward(m, d)
    self._settle_unrecorded(settle_s)

  # -- phases ---------------------------------------------------------------

  def drive_to_stairs(self):
    """drive: cruise, find the stairs, stop short of them."""
    self.rec.begin("drive")
    self.wheels.drive(StairFinder(self.model, self.data, self.ids,
                                  self.course, self.events),
                      self.course.approach)
    self.events["stop_x"] = self.trunk_x()
    self.events["stop_target_x"] = self.course.stop_target_x()

  def _transform(self, tr: wheeled.Transition, chair_from):
    ramp = wheeled.chair_transition(chair_from, self.ride_pose(), self.descent)
    self.transitions[self.rec.phase] = play_transition(
        self.model, self.data, self.ids, self.rec, self.step, self.contacts,
        tr, ramp)

  def to_walk(self):
    """to_walk: wheeled posture -> the env's walking stance."""
    self.guard.before_transform("to_walk")
    self.rec.begin("to_walk")
    com = self.com_x()
    self.events["com_x_wheels_m"] = com
    self._transform(wheeled.wheel_to_walk(self.geom, self.env.stance, com),
                    self.ride_pose())
    self.events["walk_start_x"] = self.trunk_x()
    self.events["walk_start_target_x"] = self.course.walk_start_x

  def climb(self):
    """climb: the stair policy until the env's goal, a fall or time-out.

    The env's controller sets every actuator, the seat's included, so the
    physics steps are the recorder's own (no trip control on top)."""
    if self.policy is None:
      raise ValueError("the climb needs a stair policy")
    if self._climber is None:
      self._climber = Climber(self.env)
    self.rec.begin("climb")
    climber = self._climber
    obs = climber.begin(self.rec, jax.random.PRNGKey(self.cfg.seed),
                        self.riser, self.goal_index, self.cfg.mass)
    while True:
      obs, out, readings = climber.step(self.rec, self.policy(obs))
      self.guard.after_decision(out, readings)
      if bool(out["done"]):
        break
    if len(self.ids.horizontal_act):  # the env's filter state carries on
      self._trunk_vel = np.asarray(climber.info["trunk_vel"], float)
      self._chair_acc = np.asarray(climber.info["chair_acc_low"], float)
    self.events["climb_steps"] = int(climber.info["step"])
    self.events["climb_end_x"] = self.trunk_x(self.course.departure)
    if not bool(out["success"]):
      why = ("made a forbidden touch" if bool(out["touched"])
             else "fell" if bool(out["fell"]) else "timed out")
      raise TripFailure(f"the climb {why}")

  def settle(self):
    """settle: the TG amplitude ramps to zero; waits for rest; plants."""
    self.rec.begin("settle")
    settler = Settler(self.env, self.data, self.ids, self.rec, self.step,
                      self.contacts, self.course.travel)
    legs = settler.ramp_down(self._climber.info, self.cfg.settle_s)
    settler.wait_for_rest()
    feet, legs = settler.plant(self.model, legs)
    self.events["plant_m"] = (self.env.stance[:, 2] - feet[:, 2]).tolist()
    self._walk_feet = feet
    self.wheels.hold(REST_S, legs)

  def to_wheel(self):
    """to_wheel: walking stance -> wheeled posture, chair back to ride."""
    self.guard.before_transform("to_wheel")
    self.rec.begin("to_wheel")
    com = self.com_x()
    self.events["com_x_walking_m"] = com
    feet = self.env.stance if self._walk_feet is None else self._walk_feet
    self._transform(wheeled.walk_to_wheel(self.geom, feet, com),
                    self.data.ctrl[self.ids.chair_act].copy())

  def drive_to_goal(self):
    """drive_goal: on wheels to the trip goal."""
    self.rec.begin("drive_goal")
    lane = self.course.departure
    self.wheels.drive(lambda: self.course.to_goal(self.trunk_x(lane)), lane)

  # -- the whole trip -------------------------------------------------------

  def goal_offset(self) -> np.ndarray:
    """(2,) |trunk - trip goal| (m) along and across the departure lane."""
    pos, lane = self.data.xpos[self.ids.trunk], self.course.departure
    return np.abs([lane.along(pos) - self.course.goal_x, lane.across(pos)])

  def run(self) -> dict:
    """All phases from the start; returns the report."""
    self.reset()
    reason = None
    try:
      for phase in (self.drive_to_stairs, self.to_walk, self.climb,
                    self.settle, self.to_wheel, self.drive_to_goal):
        phase()
    except TripFailure as e:
      reason = str(e)
    return self.report(reason)

  def report(self, reason=None) -> dict:
    off = self.goal_offset()
    reached = reason is None and bool(np.all(off <= GOAL_HALF))
    if reason is None and not reached:
      reason = f"stopped {off[0]:.2f} m, {off[1]:.2f} m off the goal"
    return {
        "task": self.cfg.task,
        "success": reached,
        "failure": reason,
        "time_s": self.rec.time,
        "goal_xy": list(self.course.departure.point(self.course.goal_x)),
        "final_xy": self.data.xpos[self.ids.trunk][:2].tolist(),
        "phases_run": list(self.rec.samples),
        "phases": self.rec.report(),
        "modes": self.rec.modes(),
        "transitions": self.transitions,
        "transition_bounds_deg": {
            "trunk_roll_pitch": math.degrees(wheeled.TRANSITION_MAX_TILT),
            "seat_pitch": math.degrees(wheeled.TRANSITION_MAX_SEAT_PITCH),
        },
        "events": self.events,
        "supervisor": self.guard.report(),
        "env_overrides": [list(kv) for kv in self.cfg.env_overrides],
        "passenger_kg": self.cfg.mass,
        "riser_m": self.riser,
        "seed": self.cfg.seed,
        "energy_definition": (
            "integral of sum |tau qdot| over the 28 actuated joints (legs,"
            " steering, wheels, chair); tau = actuator force + servo damping"
            " (joint damping in the MJCF)"),
    }

  def close(self):
    self.rec.close()


def run(cfg: TripConfig, policy: Policy, env_cfg=None, out_dir=None,
        policy_name: str = "") -> dict:
  """Runs a trip; with `out_dir`, writes report.json (and trip.mp4)."""
  trip = Trip(cfg, policy, env_cfg)
  try:
    report = trip.run()
  finally:
    trip.close()
  report["policy"] = policy_name
  if out_dir is not None:
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if trip.rec.frames:
      import mediapy  # pylint: disable=import-outside-toplevel

      from quadchair import render  # pylint: disable=import-outside-toplevel

      render.use_bundled_ffmpeg()
      mediapy.write_video(out / "trip.mp4", trip.rec.frames, fps=cfg.fps)
      report["video"] = str(out / "trip.mp4")
    (out / "report.json").write_text(json.dumps(report, indent=1))
  return report


def load_policy(path, task: str | None = None):
  """(policy obs -> action, the trained env config) from a checkpoint.

  Raises checkpoint.CheckpointError or TripError with a one-line reason.
  """
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  networks, params, meta = checkpoint.load_policy(path)
  env_cfg = ml_collections.ConfigDict(meta["config"]).env
  if task is not None and env_cfg.task != task:
    raise TripError(
        f"{path} was trained for {env_cfg.task!r}, not {task!r}: run the"
        f" trip with --task {env_cfg.task}"
    )
  infer = ppo.make_inference_fn(networks)(params, deterministic=True)
  key = jax.random.PRNGKey(0)
  act = jax.jit(lambda obs: infer(obs, key)[0])
  return (lambda obs: np.asarray(act(obs))), env_cfg


def main(argv=None):
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel
  from quadchair import navigation  # pylint: disable=import-outside-toplevel

  first, rest = __doc__.split("\n", 1)
  p = argparse.ArgumentParser(
      prog="python -m quadchair.trip", description=first, epilog=rest,
      formatter_class=argparse.RawDescriptionHelpFormatter,
      allow_abbrev=False,
  )
  p.add_argument("--task", required=True, choices=("ascent", "descent"))
  p.add_argument("--policy", required=True,
                 help="trained policy: workdir, checkpoint or export")
  p.add_argument("--out", required=True, type=pathlib.Path,
                 help="folder for report.json and trip.mp4")
  p.add_argument("--seed", type=int, default=0, help="(default: 0)")
  p.add_argument("--mass", type=float, default=57.0,
                 help="passenger (kg), in (0, 200] (default: 57)")
  p.add_argument("--stairs", default="straight", metavar="NAME",
                 help="a named staircase (quadchair.stairs.SCENES):"
                 " straight (the paper's), steep_18, steep_20, narrow,"
                 " domestic, l_shaped, spiral_12 or spiral (default:"
                 " straight)")
  p.add_argument("--riser", type=float, default=None,
                 help="riser (m) (default: the staircase's, 0.12 for"
                 " straight)")
  p.add_argument("--climb-goal-index", type=int, default=None,
                 help="the env's goal distance index for the climb"
                 " (default: the last, 7 m)")
  p.add_argument("--fps", type=float, default=10.0,
                 help="video frames per simulated second (default: 10)")
  p.add_argument("--no-video", action="store_true", help="no trip.mp4")
  p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                 help="env setting on top of the policy's trained config,"
                 " e.g. chair.suspension.fore_aft_hz=1.0 (repeatable; a"
                 " a model card's eval_override; wins over the card's)")
  p.add_argument("--no-card-settings", action="store_true",
                 help="leave out the env settings of the policy's model"
                 " card (an export's eval.json `eval_override`), applied by"
                 " default")
  args = p.parse_args(argv)
  try:
    sets = []
    for item in args.set:
      key, eq, value = item.partition("=")
      if not eq or not key:
        raise TripError(f"--set {item!r}: give KEY=VALUE")
      sets.append((key, value))
    card = () if args.no_card_settings else evaluate.card_settings(
        args.policy)
    cfg = TripConfig(task=args.task,
                     spec=named_trip_spec(args.stairs, args.riser),
                     mass=args.mass, seed=args.seed,
                     climb_goal_index=args.climb_goal_index,
                     fps=0.0 if args.no_video else args.fps,
                     env_overrides=card + tuple(sets))
    policy, env_cfg = load_policy(args.policy, args.task)
    report = run(cfg, policy, env_cfg, args.out, str(args.policy))
  except (TripError, checkpoint.CheckpointError, stairs.StairError,
          scene.ModelError, navigation.NavigationError) as e:
    p.exit(2, f"error: {e}\n")
  print(json.dumps({k: report[k] for k in ("task", "success", "failure",
                                            "time_s")}))
  print(f"wrote {args.out / 'report.json'}")
  return 0 if report["success"] else 1


if __name__ == "__main__":
  raise SystemExit(main())
