"""Evaluate a trained policy in C MuJoCo: success rates, comfort, videos.

  python -m quadchair.evaluate CHECKPOINT [--task ascent] [--episodes 200]
      [--workers 2] [--out report.json] [--csv episodes.csv]
      [--video run.mp4] [--riser 0.12] [--tread 0.30] [--steps 10]
      [--width 2.0] [--mass 57] [--start-noise 0.15,10]
      [--config.env.KEY=VALUE ...] [--mjx-episodes 64]
      [--executor ray [--ray-address HOST:PORT] [--retries 2]]

CHECKPOINT is a training workdir, a checkpoints/<step> folder or an exported
policy (models/policies/ascent). Episodes run in worker processes on CPU
MuJoCo (`mj_step`) with the env's own TG / IK / observation code
(quadchair.cpu_sim) and the policy's deterministic action; episode i uses
seed `--seed + i`, so a report is reproducible and independent of the
number of workers and of where they run (`--executor`: this machine's
process pool, or Ray actors; see quadchair.executor). The task is the
checkpoint's unless --task says otherwise; the scene is the
full-difficulty task unless overridden: riser = the curriculum's maximum,
goal 7 m, the heaviest passenger. An exported policy is run with its model
card's env settings (its eval.json's `eval_override`, such as the chair's
controllers), as the card was made, and a line says so; --no-card-settings
leaves them out, and --config.env.KEY=VALUE overrides win over them.
Success means arrival (quadchair.arrival): standing in the goal region
below env.arrival.stop_speed for env.arrival.hold_s.

A grid (`--grid cells.json`, see `run_grid`) runs many such cells as one
resumable job and writes one table.
"""

import argparse
import contextlib
import csv
import dataclasses
import json
import math
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

from quadchair import comfort
from quadchair import executor as executor_lib
from quadchair import stairs
from quadchair import suspension
from quadchair import validation

os.environ.setdefault("MUJOCO_GL", "egl")

G = 9.81
FLIGHT_TOLERANCE = 0.01  # m: ground this close to a level is on that level
# Row entries of `Worker._seat_set_tilt`.
SET_TILT_KEYS = tuple(
    f"seat_pitch_from_set_{part}{stat}_deg"
    for part in ("", "flight_") for stat in ("peak", "rms")) + ("flight_s",)
# The seat's slides (quadchair.suspension) by axis, for `Worker._strokes`.
SLIDES = dict(zip("xyz", (*suspension.HORIZONTAL, suspension.JOINT)))
STROKE_KEYS = tuple(f"seat_stroke_{a}_peak" for a in SLIDES) + (
    "seat_on_stops_s",)
ON_STOP = 0.98  # of the stroke: a slide this far out is on its end stop
# Row entries of `arrival_stats` summarised over episodes.
ARRIVAL_KEYS = ("peak_speed_last_metre", "peak_speed_flight",
                "time_to_stop_s")


class EvalError(ValueError):
  """Bad evaluation input; the message says what to fix."""


# --------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Scenario:
  """What to evaluate: overrides on the trained env config."""

  task: str
  riser: float | None = None  # m; None = the curriculum's maximum
  tread: float | None = None
  steps: int | None = None
  width: float | None = None
  mass: float | None = None  # kg; None = the curriculum's maximum
  start_xy: float | None = None  # m
  start_yaw_deg: float | None = None
  extra: tuple = ()  # (dotted key under env, raw value) pairs
  # A named staircase (stairs.SCENES, e.g. "spiral") in place of the
  # trained one, and its turning geometry: the L's risers before its
  # landing, a spiral's plan angle per riser (deg) and annulus radii (m).
  stairs: str | None = None
  first_flight: int | None = None
  step_angle: float | None = None
  inner_radius: float | None = None
  outer_radius: float | None = None


def env_config(meta: dict, sc: Scenario):
  """The evaluation env config: the trained one at full difficulty."""
  import ml_collections  # pylint: disable=import-outside-toplevel

  from quadchair import config as config_lib  # pylint: disable=import-outside-toplevel
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel

  cfg = ml_collections.ConfigDict(meta["config"])
  # Fields added since the checkpoint was written take their defaults.
  env = env_lib.default_config(cfg.env.task)
  env.update(cfg.env.to_dict())
  if sc.task != env.task:
    raise EvalError(
        f"the checkpoint was trained for {env.task!r}, not {sc.task!r}:"
        f" evaluate it with --task {env.task}"
    )
  _check_numbers(sc)
  # Full difficulty whatever training relaxed: every trunk, chair or
  # passenger touch (and a leg on a wall) ends the episode as a failure.
  env.termination.touch = True
  env.backend = "mujoco"  # CpuSim steps its own MjData; this is the cheap one
  # Judged on the full model, whatever training simulated (issue 17).
  env.physics_model = "full"
  cur = env.curriculum
  cur.enabled = False
  cur.by_stairs = False  # no table: no rows per staircase
  env.mix.stairs = ()  # one staircase: the trained one, or --stairs
  env.mix.weights = ()
  if sc.stairs is not None:
    try:
      named = stairs.scene_spec(sc.stairs)
    except stairs.StairError as e:
      raise EvalError(f"--stairs: {e}") from None
    env.stairs = ml_collections.ConfigDict(dict(vars(named.replace(
        max_riser=max(named.max_riser, env.stairs.max_riser)))))
    cur.kick_max = named.riser  # the riser the boxes are raised to
  cur.top_riser_jitter = 0.0
  cur.top_riser_above = 0.0
  cur.top_mass_below = 0.0
  cur.top_mass_above = 0.0
  if sc.riser is not None:
    if sc.riser < 0:
      raise EvalError(f"--riser {sc.riser}: must be >= 0")
    cur.kick_max = float(sc.riser)
  if sc.mass is not None:
    if not 0 < sc.mass <= 200:
      raise EvalError(f"--mass {sc.mass}: give a passenger mass in (0, 200] kg")
    cur.mass_max = float(sc.mass)
  if sc.tread is not None:
    env.stairs.tread = float(sc.tread)
  if sc.steps is not None:
    env.stairs.num_steps = int(sc.steps)
  if sc.width is not None:
    env.stairs.width = float(sc.width)
  for field, value in (("first_flight", sc.first_flight),
                       ("spiral_step_angle", sc.step_angle),
                       ("spiral_inner_radius", sc.inner_radius),
                       ("spiral_outer_radius", sc.outer_radius)):
    if value is not None:
      env.stairs[field] = type(env.stairs[field])(value)
  if sc.start_xy is not None:
    env.start.xy_noise = float(sc.start_xy)
  if sc.start_yaw_deg is not None:
    env.start.yaw_noise_deg = float(sc.start_yaw_deg)
  # The curriculum is off: its minima only need to stay below the maxima.
  cur.kick_min = min(cur.kick_min, cur.kick_max)
  cur.mass_min = min(cur.mass_min, cur.mass_max)
  env.stairs.max_riser = max(env.stairs.max_riser, cur.kick_max + 0.01)
  if sc.extra:
    try:
      wrapped = config_lib.apply_overrides(
          ml_collections.ConfigDict({"env": env.to_dict()}),
          [(f"env.{k}" if not k.startswith("env.") else k, v)
           for k, v in sc.extra],
      )
    except config_lib.ConfigError as e:
      raise EvalError(str(e)) from None
    env = wrapped.env
  from quadchair import compat  # pylint: disable=import-outside-toplevel

  compat.import_mjx_quietly()
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel

  try:
    validation.check_finite(env, "env")
    env_lib.check_config(env)
  except ValueError as e:
    raise EvalError(str(e)) from None
  return env


def staircase(env) -> dict:
  """What the episodes climbed: the staircase's kind, geometry and pitch
  along its walking line (deg), at the riser the boxes were raised to."""
  spec = stairs.StairSpec(**env.stairs.to_dict())
  riser = env.curriculum.kick_max
  out = {"kind": spec.kind, "num_steps": spec.num_steps, "riser": riser,
         "tread": round(stairs.walking_tread(spec), 4), "width": spec.width,
         "pitch_deg": round(stairs.pitch_deg(spec, riser), 1)}
  if spec.kind == "l_shaped":
    out["first_flight"] = spec.first_flight
  if spec.kind == "spiral":
    out.update(step_angle_deg=spec.spiral_step_angle,
               inner_radius=spec.spiral_inner_radius,
               outer_radius=spec.spiral_outer_radius)
    del out["width"]
  return out


def _check_numbers(sc: Scenario) -> None:
  """Finite scenario numbers, whole step counts, non-negative noise."""
  flags = (("riser", sc.riser), ("tread", sc.tread), ("width", sc.width),
           ("mass", sc.mass), ("start-noise", sc.start_xy),
           ("start-noise", sc.start_yaw_deg), ("step-angle", sc.step_angle),
           ("inner-radius", sc.inner_radius),
           ("outer-radius", sc.outer_radius))
  for flag, value in flags:
    if value is not None and not (validation.is_number(value)
                                  and math.isfinite(value)):
      raise EvalError(f"--{flag} {value}: must be a finite number")
  if sc.steps is not None and not (
      isinstance(sc.steps, int) and not isinstance(sc.steps, bool)
      and sc.steps >= 1):
    raise EvalError(f"--steps {sc.steps}: give a whole number of risers >= 1")
  if sc.first_flight is not None and not (
      isinstance(sc.first_flight, int) and not isinstance(sc.first_flight,
                                                          bool)):
    raise EvalError(f"--first-flight {sc.first_flight}: give a whole number"
                    " of risers")
  if min(sc.start_xy or 0, sc.start_yaw_deg or 0) < 0:
    raise EvalError("--start-noise: XY_M and YAW_DEG must be >= 0")


# --------------------------------------------------------------------------
# One episode
# --------------------------------------------------------------------------


def _dominant_frequency(signal, dt):
  """Frequency (Hz) of the largest non-DC spectral peak; nan if too short."""
  x = np.asarray(signal) - np.mean(signal)
  if len(x) < 16 or not np.any(x):
    return math.nan
  spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
  freq = np.fft.rfftfreq(len(x), dt)
  spec[0] = 0.0
  return float(freq[int(np.argmax(spec))])


def stroke_used(q, ranges) -> np.ndarray:
  """Slide positions `q` (m, (..., k)) as fractions of the stroke on their
  side, for the k slides' joint `ranges` ((k, 2) m: below and above mid
  stroke, which may differ): 1 on an end stop."""
  lo, hi = np.asarray(ranges, float).T
  return np.where(q >= 0, q / hi, q / lo)


class Worker:
  """A CpuSim and a policy, reused across the episodes of one process."""

  def __init__(self, checkpoint_path, scenario: Scenario):
    import jax  # pylint: disable=import-outside-toplevel
    import mujoco  # pylint: disable=import-outside-toplevel

    from quadchair import checkpoint  # pylint: disable=import-outside-toplevel
    from quadchair import cpu_sim  # pylint: disable=import-outside-toplevel
    from quadchair import ppo  # pylint: disable=import-outside-toplevel

    networks, params, meta = checkpoint.load_policy(checkpoint_path)
    self.meta = meta
    cfg = env_config(meta, scenario)
    self.staircase = staircase(cfg)
    self.sim = cpu_sim.CpuSim(cfg)
    sizes = {k: list(v) for k, v in self.sim.env.observation_size.items()}
    if sizes != meta["observation_size"] or (
        self.sim.env.action_size != meta["action_size"]
    ):
      raise EvalError(
          f"checkpoint expects observation sizes {meta['observation_size']}"
          f" and {meta['action_size']} actions; this scenario's env gives"
          f" {sizes} and {self.sim.env.action_size} (an override changed"
          " the sensors or the action layout)"
      )
    policy = ppo.make_inference_fn(networks)(params, deterministic=True)
    self._policy = jax.jit(lambda obs: policy(obs, jax.random.PRNGKey(0))[0])
    self._key = jax.random.PRNGKey
    m = self.sim.model
    self._acc_adr = m.sensor_adr[
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "passenger_acc")
    ]
    self._acc_site = m.site("passenger_pelvis").id
    self._act_dofs = m.actuator_trnid[:, 0]
    self._seat = comfort.SeatProbe(m)
    self._slides = {a: m.joint(n) for a, n in SLIDES.items()
                    if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0}
    self._slide_qpos = [int(j.qposadr[0]) for j in self._slides.values()]
    try:
      comfort.check_rate(1.0 / m.opt.timestep)
    except comfort.ComfortError as e:
      raise EvalError(f"seat comfort at sim_dt {m.opt.timestep:g} s: {e}"
                      ) from None

  def episode(self, seed: int, frames=None, renderer=None, traces=None):
    """Runs one episode; returns its row (dict).

    Optionally renders into `frames` and appends per-decision time series
    (seat pitch/roll in deg, passenger vertical acceleration) and
    per-physics-step ones (seat acceleration, raw and ISO 2631-1 weighted,
    m/s^2 in seat x, y, z) to `traces`.
    """
    sim = self.sim
    obs = sim.reset(self._key(seed))
    d = sim.data
    dt = sim.env.config.ctrl_dt
    start = d.qpos[:2].copy()
    goal_d0 = float(sim.info["goal_distance"])
    seat_p, seat_r, acc_z, power, seat_acc, slides = [], [], [], [], [], []
    slips, slipping, touched = 0, np.zeros(4, bool), False
    prev_toe = np.asarray(sim.last_readings.toe_pos)
    levels = self._levels()
    on_flight, speeds, approach, in_goal = [], [], [], []
    steps, out, info = 0, None, sim.info
    t0 = time.monotonic()

    def record_seat(data):
      seat_acc.append(self._seat.acceleration(data))
      slides.append(data.qpos[self._slide_qpos])

    while True:
      obs, out, info = self.sim.step(self._policy(obs),
                                     after_physics=record_seat)
      steps += 1
      r = sim.last_readings
      seat_p.append(float(out["seat_pitch"]))
      seat_r.append(float(out["seat_roll"]))
      rot = d.site_xmat[self._acc_site].reshape(3, 3)
      acc = rot @ d.sensordata[self._acc_adr:self._acc_adr + 3]
      acc_z.append(acc[2] - G)  # the accelerometer reads a - g
      power.append(np.sum(np.abs(d.actuator_force * d.qvel[self._act_dofs])))
      # A slip: a loaded toe (> 100 N) sliding faster than 0.2 m/s.
      speed = np.linalg.norm((r.toe_pos - prev_toe)[:, :2], axis=-1) / dt
      loaded = np.linalg.norm(r.toe_force, axis=-1) > 100.0
      now = loaded & (speed > 0.2)
      slips += int(np.sum(now & ~slipping))
      slipping, prev_toe = now, np.asarray(r.toe_pos)
      on_flight.append(self._on_flight(r.toe_pos, levels))
      speeds.append(float(out["speed"]))
      approach.append(float(out["goal_distance"]))
      in_goal.append(bool(out["in_goal"]))
      touched |= bool(out["touched"])
      if renderer is not None and steps % 2 == 0:
        frames.append(renderer.frame(d, arrows=self._arrows(info)))
      if bool(out["done"]):
        break
    success = bool(out["success"])
    t_end = steps * dt
    seat, seat_aw = self._seat_comfort(np.array(seat_acc))
    if traces is not None:
      traces.update(time_s=np.arange(1, steps + 1) * dt,
                    seat_pitch_deg=np.degrees(seat_p),
                    seat_roll_deg=np.degrees(seat_r),
                    passenger_acc_z=np.array(acc_z),
                    seat_time_s=np.arange(1, len(seat_acc) + 1)
                    * sim.model.opt.timestep,
                    seat_acc=np.array(seat_acc), seat_aw=seat_aw)
    return {
        "seed": seed,
        "riser_m": round(float(sim.info["riser"]), 4),
        "mass_kg": round(float(sim.info["mass"]), 2),
        "success": success,
        "fall": bool(out["fell"]),
        "diverged": bool(out["diverged"]),  # a physics blow-up (also a fall)
        "timeout": bool(out["timeout"]),
        "trunk_contact": touched,
        "time_s": t_end,
        "time_to_goal_s": t_end if success else math.nan,
        **arrival_stats(np.array(speeds), np.array(approach),
                        np.array(in_goal, bool), np.array(on_flight, bool),
                        success, dt),
        "distance_made_good_m": goal_d0 - float(out["goal_distance"]),
        "displacement_m": float(np.linalg.norm(d.qpos[:2] - start)),
        **{f"seat_{k}": v for k, v in comfort.tilt(seat_r, seat_p).items()},
        **self._seat_set_tilt(seat_p, on_flight),
        **seat,
        **self._strokes(np.array(slides)),
        "passenger_acc_z_rms": float(np.sqrt(np.mean(np.square(acc_z)))),
        "passenger_acc_z_hz": _dominant_frequency(acc_z, dt),
        "energy_j": float(np.sum(power) * dt),
        "foot_slips": slips,
        "episode_return": float(info["episode_return"]),
        "wall_s": time.monotonic() - t0,
    }

  def _strokes(self, q):
    """Peak travel of each seat slide as a fraction of its stroke that way
    (1: on its end stop; NaN without the slide), and the seconds any slide
    spent on a stop (ON_STOP), from the (physics steps, slides) positions
    `q`."""
    out = {f"seat_stroke_{a}_peak": math.nan for a in SLIDES}
    if not self._slides or not len(q):
      out["seat_on_stops_s"] = math.nan if not self._slides else 0.0
      return out
    used = stroke_used(q, [j.range for j in self._slides.values()])
    for a, peak in zip(self._slides, used.max(axis=0)):
      out[f"seat_stroke_{a}_peak"] = float(peak)
    out["seat_on_stops_s"] = float(np.sum(np.any(used >= ON_STOP, axis=1))
                                   * self.sim.model.opt.timestep)
    return out

  def _levels(self):
    """(start, goal) surface heights (m) of this episode and its riser (m)."""
    sim = self.sim
    built, riser = sim.env.arena.built, float(sim.info["riser"])
    start = sim.data.qpos[:2]
    goal = np.asarray(sim.info["goal_center"], float)
    return (float(built.surface_height(start[0], start[1], riser)),
            float(built.surface_height(goal[0], goal[1], riser)), riser)

  def _on_flight(self, toe_pos, levels) -> bool:
    """Whether the robot is on the flight: some toe is over ground off the
    start level, and not every toe is over the goal's level yet."""
    start, goal, riser = levels
    toe = np.asarray(toe_pos, float)
    ground = self.sim.env.arena.built.surface_height(toe[:, 0], toe[:, 1],
                                                    riser)
    off_start = np.any(np.abs(ground - start) > FLIGHT_TOLERANCE)
    at_goal = np.all(np.abs(ground - goal) <= FLIGHT_TOLERANCE)
    return bool(off_start and not at_goal)

  def _seat_set_tilt(self, seat_pitch, on_flight):
    """Seat pitch from its set posture (the chair's recline), peak and r.m.s.,
    over the episode and on the flight (NaN when it never was).

    The presets tilt the seat back (`chair.recline`) for footrest clearance
    on the flight, a posture the passenger sits in from the start; how far
    the seat moves away from it is what keeping the passenger level means
    (issue 18's target: within 5 deg on the flight).
    """
    recline = self.sim.env.config.chair.recline
    dev = np.degrees(np.asarray(seat_pitch, float) - recline)
    out = {}
    for name, part in (("", dev), ("flight_", dev[np.asarray(on_flight)])):
      found = len(part) > 0
      out[f"seat_pitch_from_set_{name}peak_deg"] = (
          float(np.max(np.abs(part))) if found else math.nan)
      out[f"seat_pitch_from_set_{name}rms_deg"] = (
          float(np.sqrt(np.mean(part**2))) if found else math.nan)
    out["flight_s"] = float(np.sum(on_flight)) * self.sim.env.config.ctrl_dt
    return out

  def _seat_comfort(self, acc):
    """(row entries, weighted (n, 3) signal): ISO 2631-1 at the seat.

    An episode too short to weight gets NaN and the reason.
    """
    fs = 1.0 / self.sim.model.opt.timestep
    try:
      aw, running = comfort.seat_weighted(acc, fs)
      found, error = comfort.summary(aw, running, fs), ""
    except comfort.ComfortError as e:
      aw, found, error = np.full((len(acc), 3), math.nan), {}, str(e)
    row = {f"seat_{k}": found.get(k, "" if k == "band" else math.nan)
           for k in comfort.SUMMARY_KEYS}
    row["seat_comfort_error"] = error
    return row, aw

  def _arrows(self, info):
    d = self.sim.data
    pos = d.xpos[self.sim.ids.trunk] + np.array([0, 0, 0.45])
    nav = np.asarray(self.sim.env.arena.nav_direction(info,
                                                    np.float32(pos[:2])))
    return [(pos, 0.6 * np.array([nav[0], nav[1], 0.0]), (0.1, 0.8, 0.1, 1))]


def arrival_stats(speed, approach, in_goal, on_flight, success: bool,
                  dt: float) -> dict:
  """How an episode arrived (quadchair.arrival), from per-decision trunk
  speed (m/s), geodesic distance to the goal region (m), in-goal and
  on-flight flags: whether it reached the goal region and stopped there
  (= success), its peak speed in the last metre before first reaching the
  region and on the flight (NaN where it was never there), and the time
  from first reaching the region to success (NaN without success)."""
  first = int(np.argmax(in_goal)) if in_goal.any() else len(speed)
  last_metre = speed[:first][approach[:first] <= 1.0]
  peak = lambda v: float(v.max()) if len(v) else math.nan
  return {
      "reached": bool(in_goal.any()),
      "stopped": bool(success),
      "peak_speed_last_metre": peak(last_metre),
      "peak_speed_flight": peak(speed[on_flight]),
      "time_to_stop_s": ((len(speed) - first) * dt if success
                         else math.nan),
  }


def episode_job(path, scenario: Scenario) -> executor_lib.Job:
  """Episodes of `scenario` with the policy at `path`, item = seed: one
  Worker per worker process, the policy shipped to Ray nodes."""
  return executor_lib.Job(
      Worker, (executor_lib.Policy(str(path)), scenario), Worker.episode)


# --------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------


def wilson(successes: int, n: int, z: float = 1.96):
  """95 % Wilson score interval of a success rate."""
  if n == 0:
    return (math.nan, math.nan)
  p = successes / n
  denom = 1 + z * z / n
  centre = (p + z * z / (2 * n)) / denom
  half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
  return (max(0.0, centre - half), min(1.0, centre + half))


def _throughput(rows, meta: dict) -> dict:
  """Per-core speed from the episodes' own wall times (one core each)."""
  busy = sum(r["wall_s"] for r in rows)  # s of one worker process
  sim = sum(r["time_s"] for r in rows)  # simulated s
  ctrl_dt = meta["config"]["env"]["ctrl_dt"]
  if busy <= 0:
    return {}
  return {
      "episodes_per_min_per_core": 60.0 * len(rows) / busy,
      "decisions_per_s_per_core": sim / ctrl_dt / busy,
      "sim_s_per_wall_s_per_core": sim / busy,
  }


def _bands(av_stat):
  """Annex C's words for each statistic of the comfort vector sum."""
  if av_stat is None:
    return None
  return {k: comfort.comfort_band(v) for k, v in av_stat.items()}


def summarize(rows, scenario: Scenario, meta: dict) -> dict:
  """The report of `rows`; episodes whose worker died every time they ran
  (meta's `failed_episodes`, from run_episodes) are counted and named,
  outside every other statistic."""
  n = len(rows)
  failed = meta.get("failed_episodes", [])
  s = sum(r["success"] for r in rows)
  lo, hi = wilson(s, n)

  def stat(key, values=None):
    v = np.array([r[key] for r in rows] if values is None else values, float)
    v = v[np.isfinite(v)]
    if not len(v):
      return None
    return {"mean": float(v.mean()), "p50": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "max": float(v.max())}

  return {
      "checkpoint_env_steps": meta.get("env_steps"),
      "scenario": dataclasses.asdict(scenario),
      **({"staircase": meta["staircase"]} if "staircase" in meta else {}),
      "episodes": n,
      **({"failed_episodes": len(failed), "failures": failed} if failed
         else {}),
      "success_rate": s / n if n else math.nan,
      "success_ci95": [lo, hi],
      "falls": sum(r["fall"] for r in rows),
      "diverged": sum(r["diverged"] for r in rows),
      "timeouts": sum(r["timeout"] for r in rows),
      "trunk_contacts": sum(r["trunk_contact"] for r in rows),
      "time_to_goal_s": stat("time_to_goal_s"),
      "reached_rate": (sum(r["reached"] for r in rows) / n if n
                       else math.nan),
      "stopped_rate": (sum(r["stopped"] for r in rows) / n if n
                       else math.nan),
      **{k: stat(k) for k in ARRIVAL_KEYS},
      "distance_made_good_m": stat("distance_made_good_m"),
      "seat_pitch_peak_deg": stat("seat_pitch_peak_deg"),
      "seat_pitch_rms_deg": stat("seat_pitch_rms_deg"),
      **{k: stat(k) for k in SET_TILT_KEYS},
      **{k: stat(k) for k in STROKE_KEYS},
      "seat_roll_peak_deg": stat("seat_roll_peak_deg"),
      "seat_roll_rms_deg": stat("seat_roll_rms_deg"),
      "passenger_acc_z_rms": stat("passenger_acc_z_rms"),
      "passenger_acc_z_hz": stat("passenger_acc_z_hz"),
      **{f"seat_{k}": stat(f"seat_{k}") for k in comfort.SUMMARY_KEYS
         if k != "band"},
      "seat_band": _bands(stat("seat_av")),
      "seat_comfort_errors": sum(bool(r["seat_comfort_error"]) for r in rows),
      "energy_j": stat("energy_j"),
      "foot_slips": stat("foot_slips"),
      "throughput": _throughput(rows, meta),
      "seeds": [r["seed"] for r in rows],
  }


def table(report: dict) -> str:
  lo, hi = report["success_ci95"]

  def m(key, fmt="{:.2f}"):
    v = report.get(key)
    return fmt.format(v["mean"]) if v else "-"

  failures = report.get("failures", [])
  where = report.get("staircase")
  lines = [
      *([f"staircase           {describe_staircase(where)}"] if where
        else []),
      f"episodes            {report['episodes']}",
      *([f"FAILED episodes     {len(failures)}, not counted anywhere below"
         f" (seeds {', '.join(str(f['seed']) for f in failures)}: their"
         " worker died on every try)"] if failures else []),
      f"success             {report['success_rate']:.3f}  (95% CI"
      f" {lo:.3f}-{hi:.3f})",
      f"falls / timeouts    {report['falls']} / {report['timeouts']}"
      f" ({report.get('diverged', 0)} of the falls: physics diverged)",
      f"time to goal (s)    {m('time_to_goal_s')}",
      f"arrival             reached {report['reached_rate']:.3f}, stopped"
      f" {report['stopped_rate']:.3f}; time to stop {m('time_to_stop_s')} s",
      f"  peak speed        last metre {m('peak_speed_last_metre')}, on the"
      f" flight {m('peak_speed_flight')} m/s (mean of the episodes'"
      " peaks)",
      f"distance made good  {m('distance_made_good_m')} m",
      f"seat pitch peak/rms {m('seat_pitch_peak_deg', '{:.1f}')} /"
      f" {m('seat_pitch_rms_deg', '{:.1f}')} deg",
      f"  from set recline  {m('seat_pitch_from_set_peak_deg', '{:.1f}')} /"
      f" {m('seat_pitch_from_set_rms_deg', '{:.1f}')} deg; on the flight"
      f" {m('seat_pitch_from_set_flight_peak_deg', '{:.1f}')} /"
      f" {m('seat_pitch_from_set_flight_rms_deg', '{:.1f}')} deg"
      f" ({m('flight_s', '{:.1f}')} s)",
      f"seat roll peak/rms  {m('seat_roll_peak_deg', '{:.1f}')} /"
      f" {m('seat_roll_rms_deg', '{:.1f}')} deg",
      f"passenger acc z rms {m('passenger_acc_z_rms')} m/s^2 at"
      f" {m('passenger_acc_z_hz', '{:.1f}')} Hz",
      f"seat a_w x/y/z      {m('seat_aw_x')} / {m('seat_aw_y')} /"
      f" {m('seat_aw_z')} m/s^2 (ISO 2631-1 Wd/Wd/Wk)",
      f"seat a_v            {m('seat_av')} m/s^2"
      f" ({(report.get('seat_band') or {}).get('mean', '-')});"
      f" health k {m('seat_av_health')} m/s^2",
      f"seat z MTVV / VDV   {m('seat_mtvv_z')} m/s^2 /"
      f" {m('seat_vdv_z')} m/s^1.75, crest {m('seat_crest_z', '{:.1f}')}",
  ]
  if report.get("seat_on_stops_s"):
    lines.append(
        f"seat slides x/y/z   {m('seat_stroke_x_peak')} /"
        f" {m('seat_stroke_y_peak')} / {m('seat_stroke_z_peak')} of their"
        f" stroke at peak; {m('seat_on_stops_s')} s on the stops")
  if report.get("seat_comfort_errors"):
    lines.append(f"seat comfort n/a   {report['seat_comfort_errors']}"
                 " episodes too short to weight")
  speed = report.get("throughput")
  if speed:
    lines.append(
        f"throughput          {speed['episodes_per_min_per_core']:.1f}"
        f" episodes/min/core ({speed['decisions_per_s_per_core']:.0f}"
        " decisions/s/core)")
  return "\n".join(lines)


def describe_staircase(st: dict) -> str:
  """A report's "staircase" in words: "spiral, 10 x 16.0 cm risers on 50.3
  cm treads, pitch 17.7 deg" (and the width of a flight between walls)."""
  width = f", {100 * st['width']:.0f} cm wide" if "width" in st else ""
  return (f"{st['kind']}, {st['num_steps']} x {100 * st['riser']:.1f} cm"
          f" risers on {100 * st['tread']:.1f} cm treads{width}, pitch"
          f" {st['pitch_deg']:.1f} deg")


def _strict(obj):
  """`obj` with every non-finite float replaced by None."""
  if isinstance(obj, float):
    return obj if math.isfinite(obj) else None
  if isinstance(obj, dict):
    return {k: _strict(v) for k, v in obj.items()}
  if isinstance(obj, (list, tuple)):
    return [_strict(v) for v in obj]
  return obj


def to_json(obj) -> str:
  """Strict JSON (no NaN or Infinity tokens: they become null)."""
  return json.dumps(_strict(obj), indent=1, allow_nan=False)


def _write_atomic(path: pathlib.Path, text: str):
  path.parent.mkdir(parents=True, exist_ok=True)
  with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False,
                                   suffix=".tmp") as f:
    f.write(text)
  os.replace(f.name, path)


def write_csv(path: pathlib.Path, rows):
  path.parent.mkdir(parents=True, exist_ok=True)
  tmp = path.with_suffix(path.suffix + ".tmp")
  with open(tmp, "w", newline="", encoding="utf-8") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
  os.replace(tmp, path)


def run_episodes(path, scenario: Scenario, episodes: int, workers: int,
                 seed: int, progress=True, executor=None, label=None):
  """Runs `episodes` seeded episodes; (rows sorted by seed, meta).

  On `executor` (default: this machine's pool of `workers`). The whole
  scenario is built here first (checkpoint, config, staircase, sizes), so
  bad input fails in one line before any worker starts. Episodes whose
  worker died on every try are listed in meta's `failed_episodes`.
  """
  seeds = [seed + i for i in range(episodes)]
  import tqdm  # pylint: disable=import-outside-toplevel

  worker = Worker(path, scenario)
  pool = executor or executor_lib.LocalPool(workers)
  bar = tqdm.tqdm(total=episodes, unit="ep", disable=not progress,
                  desc=label)
  rows, failed = [], []
  # Closed on the way out, so an interrupt stops the episodes in flight.
  with contextlib.closing(pool.map(episode_job(path, scenario), seeds,
                                   here=worker)) as results:
    for s, out in results:
      if isinstance(out, executor_lib.Failed):
        failed.append({"seed": s, "attempts": out.attempts,
                       "error": out.error})
      else:
        rows.append(out)
      bar.update(1)
  bar.close()
  rows.sort(key=lambda r: r["seed"])
  failed.sort(key=lambda f: f["seed"])
  meta = {**worker.meta, "staircase": worker.staircase}
  return rows, ({**meta, "failed_episodes": failed} if failed else meta)


def render_video(path, scenario: Scenario, seed: int, out: pathlib.Path,
                 fps: int = 25):
  """Renders one episode with the tracking camera and the nav direction."""
  import mediapy  # pylint: disable=import-outside-toplevel

  from quadchair import render  # pylint: disable=import-outside-toplevel

  worker = Worker(path, scenario)
  renderer = render.Renderer(worker.sim.model, 640, 480, camera="track")
  frames = []
  row = worker.episode(seed, frames=frames, renderer=renderer)
  renderer.close()
  render.use_bundled_ffmpeg()
  out.parent.mkdir(parents=True, exist_ok=True)
  mediapy.write_video(out, frames, fps=fps)
  return row, len(frames)


# --------------------------------------------------------------------------
# MJX vs CPU
# --------------------------------------------------------------------------


def mjx_outcomes(path, scenario: Scenario, seeds,
                 physics_model: str = "full") -> np.ndarray:
  """Success (bool per seed) of the same episodes in MJX (the training sim)
  on `physics_model`: "full", or "training" for the training variant.

  Episode i starts exactly as CpuSim.reset(PRNGKey(seeds[i])) does; each
  env's first episode end is recorded.
  """
  import jax  # pylint: disable=import-outside-toplevel
  import jax.numpy as jp  # pylint: disable=import-outside-toplevel

  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel
  from quadchair import curriculum  # pylint: disable=import-outside-toplevel
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  networks, params, meta = checkpoint.load_policy(path)
  cfg = env_config(meta, scenario)
  cfg.backend = "mjx"
  cfg.physics_model = physics_model
  env = env_lib.StairEnv(cfg)
  policy = ppo.make_inference_fn(networks)(params, deterministic=True)
  keys = jax.vmap(jax.random.PRNGKey)(jp.asarray(seeds))
  cur = curriculum.State(jp.zeros((), jp.int32), jp.zeros((), jp.int32),
                         jp.zeros((), jp.int32))
  state = jax.jit(jax.vmap(lambda key: env.reset_at(key, cur)))(keys)

  @jax.jit
  def chunk(carry):
    def body(c, _):
      s, finished, success = c
      action, _ = policy(s.obs, jax.random.PRNGKey(0))
      s = jax.vmap(env.step)(s, action)
      done = s.done > 0
      new = done & ~finished
      success = success | (new & (s.metrics["episode/success"] > 0))
      return (s, finished | done, success), None

    return jax.lax.scan(body, carry, None, length=100)[0]

  n = len(seeds)
  carry = (state, jp.zeros(n, bool), jp.zeros(n, bool))
  for _ in range(env.episode_steps // 100 + 1):
    carry = chunk(carry)
    if bool(jp.all(carry[1])):
      break
  return np.asarray(carry[2])


# env.physics_model -> (report key, what the printed line calls it)
MJX_GAPS = {"full": ("mjx_vs_cpu", "MJX"),
            "training": ("variant_vs_cpu", "MJX training variant")}


def mjx_gaps(path, scenario: Scenario, rows) -> dict:
  """{report key: gap} of MJX on the full model and on the training variant
  against C MuJoCo's successes in `rows`, episode for episode."""
  seeds = [r["seed"] for r in rows]
  cpu = np.array([r["success"] for r in rows])
  return {key: {"episodes": len(rows), **sampling_gap(
      cpu, mjx_outcomes(path, scenario, seeds, physics_model))}
          for physics_model, (key, _) in MJX_GAPS.items()}


def sampling_gap(cpu: np.ndarray, mjx: np.ndarray, z: float = 1.96) -> dict:
  """Two-proportion test: is the CPU/MJX success gap beyond sampling error?"""
  n1, n2 = len(cpu), len(mjx)
  p1, p2 = float(np.mean(cpu)), float(np.mean(mjx))
  pooled = (np.sum(cpu) + np.sum(mjx)) / (n1 + n2)
  se = math.sqrt(max(pooled * (1 - pooled), 0.0) * (1 / n1 + 1 / n2))
  gap = p2 - p1
  return {"cpu_success": p1, "mjx_success": p2, "gap": gap,
          "threshold": z * se, "significant": abs(gap) > z * se + 1e-12}


# --------------------------------------------------------------------------
# Grids
# --------------------------------------------------------------------------

GRID_AXES = ("task", "stairs", "riser", "tread", "steps", "width", "mass",
             "seed")


def grid_cells(spec: dict):
  """Cartesian product of the grid's axes, as (cell id, values) pairs."""
  axes = spec.get("axes", {})
  if not isinstance(axes, dict):
    raise EvalError("a grid's 'axes' must map axis names to lists of values")
  bad = [a for a, v in axes.items() if not isinstance(v, list) or not v]
  if bad:
    raise EvalError(f"grid axis {bad[0]!r} must be a non-empty list")
  seeds = axes.get("seed", [])
  if not all(isinstance(v, int) and not isinstance(v, bool) for v in seeds):
    raise EvalError("grid axis 'seed' takes whole numbers")
  unknown = sorted(set(axes) - set(GRID_AXES))
  if unknown:
    raise EvalError(
        f"unknown grid axis {unknown[0]!r}: use {', '.join(GRID_AXES)}"
    )
  if "task" not in axes:
    raise EvalError("a grid needs a 'task' axis")
  names = [a for a in GRID_AXES if a in axes]
  cells = [{}]
  for name in names:
    cells = [{**c, name: v} for c in cells for v in axes[name]]
  return [(",".join(f"{k}={c[k]}" for k in names), c) for c in cells]


def _grid_int(spec: dict, key: str, default: int) -> int:
  value = spec.get(key, default)
  if not isinstance(value, int) or isinstance(value, bool) or value < 1:
    raise EvalError(f"grid {key!r} must be a whole number >= 1, not {value!r}")
  return value


def _grid_sources(spec: dict, cells) -> dict:
  """{task: (checkpoint path, identity)}; one-line errors before any cell.

  The identity (path, env steps, a SHA-256 over the policy's arrays) keys
  the cells: a retrained or replaced checkpoint gets fresh cells.
  """
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  ckpt = spec.get("checkpoint")
  out = {}
  for task in sorted({c["task"] for _, c in cells}):
    source = ckpt.get(task) if isinstance(ckpt, dict) else ckpt
    if not isinstance(source, str):
      raise EvalError(
          f"grid has no checkpoint for task {task!r}: give \"checkpoint\":"
          f" PATH or {{\"{task}\": PATH, ...}}"
      )
    _, params, meta = checkpoint.load_policy(source)
    card = card_settings(source) if spec.get("card_settings", True) else ()
    out[task] = (source, meta, card, {
        "checkpoint": str(pathlib.Path(source).absolute()),
        "env_steps": meta.get("env_steps"),
        "policy_sha256": checkpoint.fingerprint(params),
        "card_settings": [list(kv) for kv in card],
    })
  return out


def card_settings(path) -> tuple:
  """The policy's model-card env settings (checkpoint.card_settings), and
  a line on stderr that says they are applied."""
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  card = checkpoint.card_settings(path)
  if card:
    print(f"{path}: applying its model card's env settings"
          f" ({checkpoint.describe_settings(card)}); --no-card-settings"
          " leaves them out", file=sys.stderr)
  return card


def _cell_scenario(cell: dict, extra: tuple = ()) -> Scenario:
  return Scenario(cell["task"], cell.get("riser"), cell.get("tread"),
                  cell.get("steps"), cell.get("width"), cell.get("mass"),
                  extra=extra, stairs=cell.get("stairs"))


def _finished_cell(path: pathlib.Path, key: dict):
  """The saved report of a cell if it was made for exactly `key`."""
  try:
    report = json.loads(path.read_text())
  except (OSError, ValueError):
    return None
  if report.get("cell_key") != json.loads(json.dumps(key)):
    print(f"{path.name}: made from another checkpoint, episode count or"
          " seed; running it again", file=sys.stderr)
    return None
  if report.get("failed_episodes"):
    print(f"{path.name}: {report['failed_episodes']} episodes failed last"
          " time (their worker died); running it again", file=sys.stderr)
    return None
  return report


def run_grid(spec: dict, out_dir: pathlib.Path, progress: bool = True,
             executor=None):
  """Runs every cell not yet on disk; returns the combined table rows.

  spec = {"checkpoint": {"ascent": PATH, "descent": PATH} or PATH,
          "episodes": N, "workers": W, "axes": {"task": [...], "riser": [...],
          "mass": [...], "seed": [...]}}; a cell's episodes use seeds
  seed * 100000 + i. An exported policy's model-card env settings apply
  to its cells unless the spec says "card_settings": false. Finished
  cells are kept in out_dir/cells/ (strict JSON) with the key they were made for: the checkpoint's path, env steps
  and policy digest, the episodes and the seed. A cell whose key still
  matches is skipped when the grid runs again, so an interrupted grid
  resumes; any other, or one with failed episodes, is run again. Cells
  run one after another on `executor` (default: this machine's pool of
  the grid's workers), each written as it finishes.
  """
  cells = grid_cells(spec)
  episodes = _grid_int(spec, "episodes", 50)
  workers = _grid_int(spec, "workers", 1)
  sources = _grid_sources(spec, cells)
  for _, cell in cells:  # every cell's numbers, before the first runs
    _, meta, card, _ = sources[cell["task"]]
    env_config(meta, _cell_scenario(cell, card))
  table_rows = []
  for k, (cell_id, cell) in enumerate(cells, 1):
    source, _, card, identity = sources[cell["task"]]
    seed = cell.get("seed", 0) * 100000
    key = {**identity, "episodes": episodes, "seed": seed, "cell": cell}
    path = out_dir / "cells" / f"{cell_id}.json"
    report = _finished_cell(path, key) if path.is_file() else None
    if report is None:
      sc = _cell_scenario(cell, card)
      rows, meta = run_episodes(source, sc, episodes, workers, seed,
                                progress=progress, executor=executor,
                                label=f"cell {k}/{len(cells)}")
      report = {**summarize(rows, sc, meta), "rows": rows, "cell_key": key}
      _write_atomic(path, to_json(report))
      if report.get("failed_episodes"):
        print(f"{cell_id}: {report['failed_episodes']} episodes failed"
              " (their worker died on every try); the next run of the grid"
              " runs the cell again", file=sys.stderr)
    table_rows.append(_table_row(cell, report))
  write_csv(out_dir / "table.csv", table_rows)
  return table_rows


def _table_row(cell: dict, report: dict) -> dict:
  lo, hi = report["success_ci95"]

  def mean(key):
    return (report.get(key) or {}).get("mean")

  where = report.get("staircase") or {}
  return {
      **cell,
      "pitch_deg": where.get("pitch_deg"),
      "episodes": report["episodes"],
      "success": round(report["success_rate"], 4),
      "ci95_lo": round(lo, 4),
      "ci95_hi": round(hi, 4),
      "falls": report["falls"],
      "timeouts": report["timeouts"],
      "time_to_goal_s": mean("time_to_goal_s"),
      "seat_pitch_peak_deg": mean("seat_pitch_peak_deg"),
      "passenger_acc_z_rms": mean("passenger_acc_z_rms"),
  }


def _grid_main(args) -> int:
  try:
    spec = json.loads(args.grid.read_text())
  except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
    raise EvalError(f"cannot read grid {args.grid}: {e}") from None
  if not isinstance(spec, dict):
    raise EvalError(f"grid {args.grid}: give a JSON object (see --help)")
  out_dir = args.grid_dir or args.grid.with_suffix("")
  with executor_lib.from_args(args, _grid_int(spec, "workers", 1)) as ex:
    rows = run_grid(spec, out_dir, progress=not args.no_progress,
                    executor=ex)
  keys = list(rows[0])
  print(" | ".join(keys))
  for r in rows:
    print(" | ".join(str(r[k]) for k in keys))
  print(f"wrote {out_dir / 'table.csv'}")
  return 0


# --------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------


class _HelpFormatter(argparse.RawDescriptionHelpFormatter,
                     argparse.ArgumentDefaultsHelpFormatter):
  """The module docstring as written; every flag's default, unless unset."""

  def _get_help_string(self, action):
    if action.default is None or action.default is False:
      return action.help
    return super()._get_help_string(action)


def _parser() -> argparse.ArgumentParser:
  first, rest_of_doc = __doc__.split("\n", 1)
  p = argparse.ArgumentParser(
      prog="python -m quadchair.evaluate", description=first,
      formatter_class=_HelpFormatter, epilog=rest_of_doc, allow_abbrev=False,
  )
  p.add_argument("checkpoint", nargs="?",
                 help="a training workdir, a checkpoints/<step> folder or an"
                 " exported policy")
  p.add_argument("--task", choices=("ascent", "descent"),
                 help="the task to evaluate (default: the checkpoint's)")
  p.add_argument("--episodes", type=int, default=100,
                 help="episodes to run (seeds SEED .. SEED + N - 1)")
  p.add_argument("--workers", type=int, default=1,
                 help="worker processes, one CPU core each")
  executor_lib.add_flags(p)
  p.add_argument("--seed", type=int, default=0, help="seed of episode 0")
  p.add_argument("--out", type=pathlib.Path,
                 help="write the report here (strict JSON)")
  p.add_argument("--csv", type=pathlib.Path,
                 help="write one row per episode here")
  p.add_argument("--video", type=pathlib.Path,
                 help="render episode SEED to this MP4")
  p.add_argument("--riser", type=float,
                 help="riser height in m (default: the curriculum's maximum)")
  p.add_argument("--tread", type=float,
                 help="tread depth in m (default: the trained staircase's)")
  p.add_argument("--steps", type=int,
                 help="number of risers (default: the trained staircase's)")
  p.add_argument("--width", type=float,
                 help="stair width in m (default: the trained staircase's)")
  p.add_argument("--stairs", metavar="NAME",
                 help="a named staircase in place of the trained one, at its"
                 " own riser unless --riser: one of"
                 f" {', '.join(sorted([*stairs.SCENES, *stairs.ALIASES]))}")
  p.add_argument("--first-flight", type=int, metavar="N",
                 help="l_shaped: risers before the landing")
  p.add_argument("--step-angle", type=float, metavar="DEG",
                 help="spiral: plan angle per riser")
  p.add_argument("--inner-radius", type=float, metavar="M",
                 help="spiral: the walking annulus's inner radius")
  p.add_argument("--outer-radius", type=float, metavar="M",
                 help="spiral: the walking annulus's outer radius")
  p.add_argument("--mass", type=float,
                 help="passenger mass in kg, (0, 200] (default: the"
                 " curriculum's maximum)")
  p.add_argument("--start-noise", metavar="XY_M,YAW_DEG",
                 help="uniform start noise, e.g. 0.15,10 (default: the"
                 " trained config's)")
  p.add_argument("--grid", type=pathlib.Path,
                 help="JSON grid of cells; see quadchair.evaluate.run_grid")
  p.add_argument("--grid-dir", type=pathlib.Path,
                 help="where the grid's cells and table go (default: the"
                 " grid file's path without .json)")
  p.add_argument("--mjx-episodes", type=int, default=0,
                 help="also run the first N episodes in MJX (full model"
                 " and training variant); report if their success differs"
                 " from C MuJoCo's beyond sampling error")
  p.add_argument("--no-card-settings", action="store_true",
                 help="leave out the env settings of the policy's model"
                 " card (an export's eval.json `eval_override`), which are"
                 " applied by default; --config.env.* overrides win either"
                 " way")
  p.add_argument("--no-progress", action="store_true",
                 help="no progress bar")
  p.add_argument("--print-config", action="store_true",
                 help="print the evaluation env config (JSON) and exit")
  return p


def _parse(argv):
  args, rest = _parser().parse_known_args(argv)
  extra = []
  for a in rest:
    if not a.startswith("--config.") or "=" not in a:
      raise EvalError(f"unknown argument {a!r}; see --help")
    key, raw = a[len("--config."):].split("=", 1)
    if key.split(".", 1)[0] in ("ppo", "train"):
      raise EvalError(
          f"--config.{key}: evaluation overrides env settings only"
          " (--config.env.KEY=VALUE)"
      )
    extra.append((key, raw))
  return args, tuple(extra)


def _scenario(args, extra) -> Scenario:
  xy = yaw = None
  if args.start_noise:
    try:
      xy, yaw = (float(v) for v in args.start_noise.split(","))
    except ValueError:
      raise EvalError("--start-noise wants XY_M,YAW_DEG, e.g. 0.15,10") from None
  return Scenario(args.task, args.riser, args.tread, args.steps, args.width,
                  args.mass, xy, yaw, extra, stairs=args.stairs,
                  first_flight=args.first_flight, step_angle=args.step_angle,
                  inner_radius=args.inner_radius,
                  outer_radius=args.outer_radius)


def main(argv=None) -> int:
  args, extra = _parse(sys.argv[1:] if argv is None else argv)
  if args.grid:
    return _grid_main(args)
  if not args.checkpoint:
    raise EvalError("give CHECKPOINT (a workdir, checkpoint or export)")
  if args.episodes < 1 or args.workers < 1 or args.mjx_episodes < 0:
    raise EvalError("--episodes and --workers must be at least 1,"
                    " --mjx-episodes at least 0")
  path = pathlib.Path(args.checkpoint)
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  meta = checkpoint.load_policy(path)[2]  # fail fast, in one line
  if args.task is None:
    args.task = meta["config"]["env"]["task"]
  card = () if args.no_card_settings else card_settings(path)
  scenario = _scenario(args, card + extra)
  cfg = env_config(meta, scenario)  # validates overrides before workers start
  if args.print_config:
    print(json.dumps(cfg.to_dict(), indent=1))
    return 0
  with executor_lib.from_args(args, args.workers) as ex:
    rows, meta = run_episodes(path, scenario, args.episodes, args.workers,
                              args.seed, progress=not args.no_progress,
                              executor=ex)
  report = summarize(rows, scenario, meta)
  if args.mjx_episodes:
    report.update(mjx_gaps(path, scenario, rows[:args.mjx_episodes]))
  print(table(report))
  for key, what in MJX_GAPS.values():
    if key in report:
      g = report[key]
      flag = ("BEYOND sampling error" if g["significant"]
              else "within sampling error")
      print(f"{what} vs CPU success ({g['episodes']} episodes):"
            f" {g['mjx_success']:.3f} vs {g['cpu_success']:.3f},"
            f" gap {g['gap']:+.3f} ({flag})")
  if args.out:
    _write_atomic(args.out, to_json(report))
    print(f"wrote {args.out}")
  if args.csv:
    write_csv(args.csv, rows)
    print(f"wrote {args.csv}")
  if args.video:
    row, n = render_video(path, scenario, args.seed, args.video)
    print(f"wrote {args.video} ({n} frames, success={row['success']})")
  return 0


def run(argv=None) -> int:
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel
  from quadchair import navigation  # pylint: disable=import-outside-toplevel
  from quadchair import scene  # pylint: disable=import-outside-toplevel
  from quadchair import stairs  # pylint: disable=import-outside-toplevel

  try:
    return main(argv)
  except (EvalError, executor_lib.ExecutorError, checkpoint.CheckpointError,
          stairs.StairError, scene.ModelError,
          navigation.NavigationError) as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  except KeyboardInterrupt:
    print("interrupted: a grid keeps its finished cells (run it again to"
          " resume); nothing else was written", file=sys.stderr)
    return 130


if __name__ == "__main__":
  sys.exit(run())
