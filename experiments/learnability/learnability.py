"""Can PPO learn the stair task from where it starts? Measured on the CPU.

  python experiments/learnability/learnability.py [--config=ascent]
      [--config.KEY=VALUE] [--seeds 16] [--levels 0,7,19] [--max-seconds 20]
      [--workers 2] [--only {rollouts,clearance,budget}] [--ideal]
      [--json OUT]

Issue 13 doubts that the ascent preset can learn its 12 cm stairs in its
budget; the review it cites (learnability_review.md) gives leads. This
script measures them with the package's own code (cpu_sim's Controller,
env.touching, the env's touch samples, curriculum.update), so any change to
the env, gait, curriculum or preset shows up here without editing it:

rollouts   C MuJoCo at every curriculum level and at named cells (flat,
           6, 12, 14 cm risers x 10, 35, 57 kg, full goal distance) with
           zero action and with PPO's first exploration: Gaussian noise of
           std ppo.init_noise_std on every action entry, fresh each
           decision (the env clips it to [-1, 1]). Outcome rates, the geoms
           of the first touch, tilt, toe force, drift, flight and length.
clearance  signed distance minus radius of the touch samples env.touching
           checks (trunk, chair and passenger) to the stair boxes and the
           floor: (a) the env's start stance placed along the staircase at
           trunk pitches -10..20 deg with the chair at its levelling rule's
           target; (b) the minimum per geom over the zero-action rollouts,
           and the trunk pitch the gait produces there.
budget     curriculum.update, vmapped over simulated envs, fed episodes
           drawn from each level's measured rollouts, for the preset's
           num_timesteps / num_envs decisions per env.
horizon    1 / (1 - discounting) in decisions and seconds; goal, fall and
           dense reward after reward_scaling.

Episodes are capped at --max-seconds (a time-out there); the budget model
counts a capped episode as a failure lasting the env's full time limit.
"""

import argparse
import collections
import concurrent.futures
import dataclasses
import itertools
import json
import math
import multiprocessing
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
# The imports below need the repository root on the path first.
# pylint: disable=wrong-import-position

from brax.training.acme import running_statistics
import jax
import jax.numpy as jp
import mujoco
import numpy as np

from quadchair import chair
from quadchair import config
from quadchair import cpu_sim
from quadchair import curriculum
from quadchair import ppo
from quadchair import sensors
from quadchair import stairs
from quadchair import touch

# pylint: enable=wrong-import-position

NAMED_RISERS = {"flat": 0.0, "6 cm": 0.06, "12 cm": 0.12, "14 cm": 0.14}  # m
NAMED_MASSES = (10.0, 35.0, 57.0)  # kg
STATIC_RISERS = (0.06, 0.12, 0.14, 0.16)  # m
STATIC_PITCHES = (-10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0)  # deg, nose up
STATIC_DX = 0.02  # m between trunk positions of the static sweep
TIE = 1e-3  # m, clearances this close to the minimum count as it
CONTACT_N = 1.0  # N, a toe in contact (the critic's contact flag)
NEAR_STAIRS = 1.0  # m, trunk within this of the flight counts as on it
MARKS = (0.10, 0.25, 0.50, 0.75, 1.00)  # fractions of the run
IDEAL_SPEED = 0.8  # m/s of the "ideal" policy of the budget model
POLICIES = ("zero", "noise")
SURFACES = ("stairs", "floor", "wall")  # rows of `clearance`
OBS_EVERY = 5  # decisions between privileged observations kept


@dataclasses.dataclass(frozen=True)
class Cell:
  """One rollout setting: a curriculum level, optionally overridden."""

  name: str
  level: int
  overrides: tuple = ()  # (key, value) pairs for CpuSim.reset


def level_cells(cfg, levels) -> list[Cell]:
  """The curriculum levels as cells, named by their scene parameters."""
  cc = cfg.env.curriculum
  cells = []
  for level in levels:
    p = curriculum.params(cc, level)
    cells.append(Cell(
        f"L{level} ({100 * float(p.riser):.1f} cm, {float(p.distance):.2f}"
        f" m, {float(p.mass):.0f} kg)", level))
  return cells


def named_cells(cfg) -> list[Cell]:
  """Risers x masses at the full goal, run at the top curriculum level."""
  cc = cfg.env.curriculum
  top = curriculum.num_levels(cc) - 1
  goal = len(curriculum.goal_distances(cc)) - 1
  return [
      Cell(f"{name} {mass:.0f} kg", top,
           (("riser", riser), ("mass", mass), ("goal_index", goal)))
      for name, riser in NAMED_RISERS.items() for mass in NAMED_MASSES
  ]


# ---------------------------------------------------------------------------
# Geometry: the env's touch samples, per geom
# ---------------------------------------------------------------------------
# Reading the samples and boxes env.touching uses (its judge's and arena's),
# rather than rebuilding them, keeps this tool on the env's geometry.


def touch_geoms(env) -> np.ndarray:
  """Geoms env.touching checks: trunk/chair/passenger, then legs (walls)."""
  return np.concatenate([env.ids.body_geoms,
                         np.unique(env.judge.leg_samples.geom)])


def geom_name(model: mujoco.MjModel, g: int) -> str:
  """The MJCF name, or `body#k` for the k-th unnamed geom of a body."""
  name = model.geom(g).name
  if name:
    return name
  body = model.geom_bodyid[g]
  siblings = np.flatnonzero(model.geom_bodyid == body)
  return f"{model.body(body).name}#{list(siblings).index(g)}"


def clearance(env, riser, geom_xpos, geom_xmat):
  """(3, G) clearance (m) of env.touching's samples to SURFACES.

  Rows: trunk/chair/passenger samples to the stair boxes, to the floor,
  and those plus the leg samples (toes, wheels, LiDAR heads) to the walls.
  Signed distance minus sample radius, the minimum over a geom's samples,
  +inf where env.touching does not check the pair; negative exactly where
  it sees a touch. Columns follow `touch_geoms(env)`.
  """
  body, legs = env.judge.body_samples, env.judge.leg_samples
  a = env.arena
  solid, walls, wall_centers = a.solid, a.walls, a.wall_centers
  geoms = touch_geoms(env)
  index = {int(g): i for i, g in enumerate(geoms)}
  seg_body = np.array([index[int(g)] for g in body.geom])
  seg_legs = np.array([index[int(g)] for g in legs.geom])
  per_geom = lambda v, seg: jax.ops.segment_min(v, seg, len(geoms))
  pb = touch.world_points(body, geom_xpos, geom_xmat)
  pl = touch.world_points(legs, geom_xpos, geom_xmat)
  to_stairs = jp.full(len(geoms), jp.inf)
  if solid.half.shape[0]:
    d = touch.box_distance(pb, a.box_centers(a.fixed(riser)), solid)
    to_stairs = per_geom(jp.min(d, axis=1) - body.radius, seg_body)
  to_floor = per_geom(pb[:, 2] - body.radius, seg_body)
  to_walls = jp.full(len(geoms), jp.inf)
  if wall_centers.shape[0]:
    pts = jp.concatenate([pb, pl])
    dw = touch.box_distance(pts, jp.asarray(wall_centers), walls)
    r = np.concatenate([body.radius, legs.radius])
    to_walls = per_geom(jp.min(dw, axis=1) - r,
                        np.concatenate([seg_body, seg_legs]))
  return jp.stack([to_stairs, to_floor, to_walls])


class Probe:
  """A CpuSim plus jitted views of its env's geometry and orientation."""

  def __init__(self, cfg):
    self.cfg = cfg
    self.sim = cpu_sim.CpuSim(cfg.env)
    env = self.sim.env
    self.env = env
    self.geoms = touch_geoms(env)
    self.names = [geom_name(env.mj_model, g) for g in self.geoms]
    self.n_body = len(env.ids.body_geoms)
    self.check = jax.jit(
        lambda r, x, m: (env.touching(env.arena.fixed(r), x, m),
                         clearance(env, r, x, m)))
    self.pitch = jax.jit(lambda rot: sensors.pitch_roll(rot)[0])
    fixed = env.arena.fixed  # the env's own staircase at a riser
    self.surface = jax.jit(lambda r, xy: env.surface_height(fixed(r), xy))
    self.start = jax.jit(lambda k, r: env.start_qpos(k, fixed(r)))

  def look(self, riser, data: mujoco.MjData):
    """(env.touching, (3, G) clearance to SURFACES) of `data`."""
    hit, c = self.check(np.float32(riser), np.float32(data.geom_xpos),
                        np.float32(data.geom_xmat).reshape(-1, 3, 3))
    return bool(hit), np.asarray(c)

  def touch_label(self, c) -> list[str]:
    """The touching geoms of a clearance array, `name@surface`."""
    return [f"{self.names[i]}@{surface}"
            for surface, row in zip(SURFACES, c)
            for i in np.flatnonzero(row < 0)]


# ---------------------------------------------------------------------------
# Rollouts
# ---------------------------------------------------------------------------


def decide(sim: cpu_sim.CpuSim, action, after_update):
  """CpuSim.step, calling `after_update(data)` after each TG update.

  These are the states the env's quick_fall checks (tilt and touch).
  Returns (outcome dict, readings).
  """
  m, d = sim.model, sim.data
  count = itertools.count(1)
  n_sub = sim.controller.n_sub

  def physics_step():
    mujoco.mj_step(m, d)
    if next(count) % n_sub == 0:
      after_update(d)

  obs, out, info, readings = sim.controller.decide(sim.info, m, d, action,
                                                   physics_step)
  sim.info, sim.obs, sim.last_readings = info, obs, readings
  return out, readings


def episode(probe: Probe, cell: Cell, std: float, seed: int,
            max_steps: int) -> dict:
  """One seeded episode; std 0 is the zero action. Returns its record.

  The reset key and the noise stream depend on the seed only, so the zero
  and the noisy policy start from the same scene and pose.
  """
  sim, env = probe.sim, probe.env
  sim.reset(jax.random.PRNGKey(seed), level=cell.level,
            overrides=dict(cell.overrides))
  riser = float(sim.info["riser"])
  noise = np.random.default_rng(seed)
  y0 = float(sim.last_readings.pos[1])
  low = np.full((len(SURFACES), len(probe.geoms)), np.inf)
  first = {"touch": None, "x": None, "now": False}

  def after_update(d):
    hit, c = probe.look(riser, d)
    np.minimum(low, c, out=low)
    first["now"] |= hit
    if hit and first["touch"] is None:
      first["touch"] = probe.touch_label(c) or ["?"]
      first["x"] = float(d.qpos[0])

  tilt = toe = drift = 0.0
  flight = 0
  terms = collections.Counter()
  pitch, xs, obs = [], [], []
  for step in range(1, max_steps + 1):
    action = std * noise.standard_normal(env.action_size)
    first["now"] = False
    out, r = decide(sim, action.astype(np.float32), after_update)
    force = np.linalg.norm(r.toe_force, axis=-1)
    tilt = max(tilt, math.degrees(float(out["tilt"])))
    toe = max(toe, float(force.max()))
    flight += bool(np.all(force < CONTACT_N))
    drift = max(drift, abs(float(r.pos[1]) - y0))
    pitch.append(math.degrees(float(probe.pitch(r.rot))))
    xs.append(float(r.pos[0]))
    if step % OBS_EVERY == 1:
      obs.append(np.asarray(sim.obs["privileged_state"]))
    for k, v in out["terms"].items():
      terms[k] += float(v)
    if bool(out["done"]):
      break
  end = ("success" if out["success"] else "fell" if out["fell"]
         else "timeout" if out["timeout"] else "cap")
  return {
      "cell": cell.name, "seed": seed, "riser": riser,
      "goal_index": int(sim.info["goal_index"]), "end": end,
      "cause": fall_cause(env, out, first["now"]), "touch": first["touch"],
      "touch_x": first["x"], "steps": step,
      "length_s": step * env.config.ctrl_dt, "tilt_deg": tilt,
      "toe_peak_n": toe, "drift_m": drift, "flight": flight / step,
      "terms": dict(terms),
      "clear_min": low.tolist(), "pitch_deg": pitch, "x": xs,
      "obs": np.array(obs),
  }


def fall_cause(env, out, touched_now: bool) -> str | None:
  """Why the last decision ended the episode as a fall, if it did.

  touch: env.touching at one of its TG updates (with touch termination);
  tilt: tilt above the limit at its end; other: out of bounds, non-finite,
  or a tilt seen only at an intermediate TG update.
  """
  term = env.config.termination
  if not bool(out["fell"]):
    return None
  if term.touch and touched_now:
    return "touch"
  if math.degrees(float(out["tilt"])) > term.max_tilt_deg:
    return "tilt"
  return "other"


_PROBE = None


def _init_worker(cfg):
  global _PROBE
  _PROBE = Probe(cfg)


def _run_task(task, probe=None):
  cell, policy, std, seed, max_steps = task
  e = episode(probe or _PROBE, cell, std, seed, max_steps)
  return {**e, "policy": policy}


def rollouts(probe: Probe, cells, seeds, max_steps, workers) -> list[dict]:
  """Every cell x policy x seed, on `workers` processes (1: this one)."""
  cfg = probe.cfg
  stds = {"zero": 0.0, "noise": float(cfg.ppo.init_noise_std)}
  tasks = [(c, pol, stds[pol], seed, max_steps) for c in cells
           for pol in POLICIES for seed in range(seeds)]
  if workers <= 1:
    return [_run_task(t, probe) for t in tasks]
  ctx = multiprocessing.get_context("spawn")
  with concurrent.futures.ProcessPoolExecutor(
      workers, mp_context=ctx, initializer=_init_worker,
      initargs=(cfg,)) as pool:
    return list(pool.map(_run_task, tasks, chunksize=4))


def summarize(episodes: list[dict]) -> dict:
  """Rates and medians of one cell x policy."""
  n = len(episodes)
  rate = lambda pred: sum(map(pred, episodes)) / n
  med = lambda k: float(np.median([e[k] for e in episodes]))
  touches = collections.Counter(
      name for e in episodes if e["cause"] == "touch" for name in e["touch"])
  return {
      "n": n,
      "success": rate(lambda e: e["end"] == "success"),
      "fell": rate(lambda e: e["end"] == "fell"),
      "touch": rate(lambda e: e["cause"] == "touch"),
      "tilt": rate(lambda e: e["cause"] == "tilt"),
      "other": rate(lambda e: e["cause"] == "other"),
      "timeout": rate(lambda e: e["end"] in ("timeout", "cap")),
      "touch_geoms": dict(touches.most_common()),
      "tilt_deg": med("tilt_deg"),
      "tilt_deg_max": max(e["tilt_deg"] for e in episodes),
      "toe_peak_n": med("toe_peak_n"),
      "drift_m": med("drift_m"),
      "flight": float(np.mean([e["flight"] for e in episodes])),
      "length_s": med("length_s"),
      "touch_x": (float(np.median([e["touch_x"] for e in episodes
                                   if e["cause"] == "touch"]))
                  if touches else None),
  }


def by_cell(episodes):
  """{(cell name, policy): [episodes]} in first-seen order."""
  groups = {}
  for e in episodes:
    groups.setdefault((e["cell"], e["policy"]), []).append(e)
  return groups


# ---------------------------------------------------------------------------
# Clearance
# ---------------------------------------------------------------------------


def pitched_quat(yaw: float, pitch_up: float) -> np.ndarray:
  """Quaternion of heading `yaw` then nose-up `pitch_up` (rad)."""
  qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
  qy = np.array([math.cos(-pitch_up / 2), 0.0, math.sin(-pitch_up / 2), 0.0])
  q = np.zeros(4)
  mujoco.mju_mulQuat(q, qz, qy)
  return q


def static_pose(probe: Probe, riser, pitch_deg):
  """x -> qpos: the env's start stance with the trunk at x, the stance's
  stand height above the surface under it, pitched nose-up by `pitch_deg`, the chair at
  its levelling rule's target for that pitch."""
  env, cfg = probe.env, probe.cfg.env
  start = env.arena.built.start(cfg.task)
  pitch = math.radians(pitch_deg)
  q = np.asarray(probe.start(jax.random.PRNGKey(0), np.float32(riser)))
  q = q.astype(float)
  q[3:7] = pitched_quat(start.yaw, pitch)
  q[env.ids.chair_qpos] = np.asarray(
      chair.targets(cfg.chair, pitch, pitch, cfg.task == "descent",
                    chair.Feedback.at_rest(
                        np.clip(pitch, 0.0, cfg.chair.arm_max)),
                    env.chair_plant))

  def at(x):
    xy = np.array([x, start.y], np.float32)
    z = float(probe.surface(np.float32(riser), xy)) + env.stand_height
    return np.concatenate([xy, [z], q[3:]])

  return at


def sweep_xs(probe: Probe) -> np.ndarray:
  """Trunk x (m) from the ascent start to 1 m onto the upper landing."""
  spec = probe.env.arena.built.spec
  x_land = (spec.num_steps - 1) * spec.tread
  start = probe.env.arena.built.start("ascent").x
  return np.arange(start, x_land + 1.0 + 1e-9, STATIC_DX)


def static_sweep(probe: Probe, riser, pitch_deg, xs) -> dict:
  """Clearance of each body geom along the staircase for one pitch.

  Returns per geom the minimum (m) and the first trunk x within TIE of it
  (the treads repeat, so the minimum does too), the worst geom, and the
  first trunk x at which any body geom touches (None if never) with the
  geoms touching then and the front toes' x.
  """
  m = probe.sim.model
  d = mujoco.MjData(m)
  nb = probe.n_body
  toe = [probe.env.ids.toe_geoms[i] for i in (0, 1)]
  pose = static_pose(probe, riser, pitch_deg)
  rows, first = [], None
  for x in xs:
    d.qpos[:] = pose(x)
    mujoco.mj_kinematics(m, d)
    c = probe.look(riser, d)[1]
    st = np.minimum(c[0], c[1])[:nb]
    rows.append(st)
    if first is None and np.any(st < 0):
      first = {"x": float(x), "toe_x": float(d.geom_xpos[toe, 0].max()),
               "geoms": probe.touch_label(c[:2])}
  rows = np.array(rows)  # (x, geom)
  low = rows.min(axis=0)
  at = xs[np.argmax(rows <= low + TIE, axis=0)]
  worst = int(np.argmin(low))
  return {
      "riser": riser, "pitch_deg": pitch_deg,
      "per_geom": {probe.names[i]: [float(low[i]), float(at[i])]
                   for i in range(nb)},
      "worst": probe.names[worst], "min": float(low[worst]),
      "x_min": float(at[worst]), "first_touch": first,
  }


def dynamic_clearance(probe: Probe, episodes, columns) -> dict:
  """{geom: {column: min clearance (m)}} over zero-action episodes.

  `columns` maps a column name to a predicate on an episode; the "walls"
  column reads the clearance to the walls, the others to stairs or floor.
  """
  zero = [e for e in episodes if e["policy"] == "zero"]
  out = {n: {} for n in probe.names}
  for col, pred in columns.items():
    chosen = [e for e in zero if pred(e)]
    if not chosen:
      continue
    low = np.min([e["clear_min"] for e in chosen], axis=0)
    low = low[2] if col == "walls" else np.minimum(low[0], low[1])
    for n, v in zip(probe.names, low):
      out[n][col] = float(v)
  return out


def pitch_percentiles(episodes, pred) -> dict | None:
  """Median, 5th and 95th percentile of trunk pitch (deg) over decisions
  of the zero-action episodes where `pred(episode, x)` holds."""
  vals = [p for e in episodes if e["policy"] == "zero"
          for p, x in zip(e["pitch_deg"], e["x"]) if pred(e, x)]
  if not vals:
    return None
  p5, p50, p95 = np.percentile(vals, [5, 50, 95])
  return {"n": len(vals), "p5": float(p5), "median": float(p50),
          "p95": float(p95)}


# ---------------------------------------------------------------------------
# Critic observation normaliser
# ---------------------------------------------------------------------------


def normalised(early, late, prior: float, late_weight: float):
  """|late| normalised by brax's running statistics after `early` counted
  as `prior` samples, then `late` counted as `late_weight` in one update
  (PPO updates the statistics with each batch before using it)."""
  state = running_statistics.init_state(jp.zeros(early.shape[1]))
  w = lambda x, total: jp.full(len(x), total / len(x))
  state = running_statistics.update(state, jp.asarray(early),
                                    weights=w(early, prior))
  if late_weight:
    state = running_statistics.update(state, jp.asarray(late),
                                      weights=w(late, late_weight))
  z = running_statistics.normalize(jp.asarray(late), state)
  return np.abs(np.asarray(z)), np.asarray(state.std)


def normaliser_check(cfg, episodes, iterations=(1, 10), top: int = 3):
  """The critic's observation normaliser when the first env leaves the
  distance levels, i.e. the order PPO sees the data in.

  brax's running statistics of the privileged observations of levels
  0..distance_levels-1 (counted as `k` PPO iterations of env steps), then
  one env's unroll of higher-level observations enters a batch. Returns
  the `top` entries with the largest |normalised| value: raw ranges, the
  std before, and that value for each `k`.
  """
  nd = cfg.env.curriculum.distance_levels
  early = [e["obs"] for e in episodes
           if e["level"] is not None and e["level"] < nd]
  late = [e["obs"] for e in episodes
          if e["level"] is not None and e["level"] >= nd]
  if not early or not late:
    return {}
  early, late = np.concatenate(early), np.concatenate(late)
  z0, std0 = normalised(early, late, len(early), 0.0)
  per_iter = ppo.steps_per_iteration(cfg.ppo)
  unroll = cfg.ppo.unroll_length
  zk = {k: normalised(early, late, k * per_iter - unroll, unroll)[0]
        for k in iterations}
  worst = np.argsort(zk[iterations[0]].max(axis=0))[::-1][:top]
  return {
      "samples": [len(early), len(late)],
      "steps_per_iteration": per_iter,
      "entries": [{
          "index": int(i),
          "early": [float(early[:, i].min()), float(early[:, i].max())],
          "late": [float(late[:, i].min()), float(late[:, i].max())],
          "std": float(std0[i]), "max_abs_z": float(z0[:, i].max()),
          "max_abs_z_after": {k: float(z[:, i].max()) for k, z in zk.items()},
      } for i in worst],
  }


# ---------------------------------------------------------------------------
# Curriculum budget model
# ---------------------------------------------------------------------------


def level_tables(episodes, levels, episode_steps):
  """(success (L, K) bool, length (L, K) decisions) per level from rollouts.

  A capped episode counts as a failure lasting the env's time limit.
  """
  success, length = [], []
  for level in levels:
    eps = [e for e in episodes if e["level"] == level]
    success.append([e["end"] == "success" for e in eps])
    length.append([episode_steps if e["end"] == "cap" else e["steps"]
                   for e in eps])
  return np.array(success), np.array(length, np.int32)


def ideal_tables(cfg):
  """Success 1, length = goal distance / IDEAL_SPEED, for every level."""
  cc = cfg.env.curriculum
  levels = range(curriculum.num_levels(cc))
  dist = [float(curriculum.params(cc, lv).distance) for lv in levels]
  steps = [max(1, math.ceil(dd / IDEAL_SPEED / cfg.env.ctrl_dt))
           for dd in dist]
  return (np.ones((len(dist), 1), bool),
          np.array(steps, np.int32)[:, None])


def budget(cc, success, length, decisions: int, n_envs: int, seed: int = 0):
  """Levels (T, N) of `n_envs` envs under curriculum.update.

  Each env plays episodes back to back; each episode is drawn uniformly
  from its level's measured (success, length) pairs, and
  curriculum.update sees it when it ends.
  """
  success, length = jp.asarray(success), jp.asarray(length)
  k = success.shape[1]
  update = jax.vmap(lambda s, d, ok: curriculum.update(cc, s, d, ok))

  def draw(key, level):
    i = jax.random.randint(key, level.shape, 0, k)
    return success[level, i], length[level, i]

  def step(carry, key):
    state, left, ok = carry
    left = left - 1
    done = left <= 0
    state = update(state, done, ok)
    new_ok, new_len = draw(key, state.level)
    left = jp.where(done, new_len, left)
    ok = jp.where(done, new_ok, ok)
    return (state, left, ok), state.level

  @jax.jit
  def run(key):
    k_init, k_first, k_steps = jax.random.split(key, 3)
    state = jax.vmap(lambda kk: curriculum.init(cc, kk))(
        jax.random.split(k_init, n_envs))
    ok, left = draw(k_first, state.level)
    _, levels = jax.lax.scan(step, (state, left, ok),
                             jax.random.split(k_steps, decisions))
    return levels

  return np.asarray(run(jax.random.PRNGKey(seed)))


def budget_summary(levels: np.ndarray, num_levels: int) -> dict:
  """Level histograms at MARKS and the time with half the envs at the top."""
  t = levels.shape[0]
  hist = {}
  for mark in MARKS:
    row = levels[max(int(round(mark * t)) - 1, 0)]
    hist[f"{mark:.0%}"] = (np.bincount(row, minlength=num_levels)
                           / len(row)).tolist()
  top = (levels == num_levels - 1).mean(axis=1)
  return {"at_mark": hist, "half_at_top": float(np.mean(top >= 0.5)),
          "top_final": float(top[-1])}


# ---------------------------------------------------------------------------
# Discount horizon and reward scale
# ---------------------------------------------------------------------------


def horizon(cfg, episodes) -> dict:
  """Effective horizon and rewards after reward_scaling."""
  pc, env = cfg.ppo, cfg.env
  h = 1.0 / (1.0 - pc.discounting)
  scale = pc.reward_scaling
  rew = env.reward
  out = {
      "discounting": pc.discounting, "horizon_decisions": h,
      "horizon_s": h * env.ctrl_dt, "reward_scaling": scale,
      "goal": rew.goal * rew.scales.goal * scale,
      "fall": rew.fall * rew.scales.fall * scale,
  }
  for pol in POLICIES:
    eps = [e for e in episodes if e["policy"] == pol]
    if eps:
      steps = sum(e["steps"] for e in eps)
      terms = {k: sum(e["terms"].get(k, 0.0) for e in eps) / steps * scale
               for k in sorted({k for e in eps for k in e["terms"]})}
      out[f"terms_per_step_{pol}"] = terms
      out[f"dense_per_step_{pol}"] = sum(
          v for k, v in terms.items() if k not in ("goal", "fall"))
  full = len(curriculum.goal_distances(env.curriculum)) - 1
  wins = [e["steps"] for e in episodes
          if e["end"] == "success" and e["goal_index"] == full]
  if wins:
    out["full_goal_success_steps"] = float(np.median(wins))
    out["goal_discount_at_start"] = pc.discounting ** float(np.median(wins))
  return out


# ---------------------------------------------------------------------------
# Markdown
# ---------------------------------------------------------------------------


def table(header, rows) -> str:
  lines = ["| " + " | ".join(header) + " |",
           "| " + " | ".join("---" for _ in header) + " |"]
  lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
  return "\n".join(lines)


def rollout_table(groups) -> str:
  rows = []
  for (cell, pol), eps in groups.items():
    s = summarize(eps)
    geoms = ", ".join(f"{k} {v}" for k, v in s["touch_geoms"].items())
    rows.append([
        cell, pol, s["n"], f"{s['success']:.2f}", f"{s['fell']:.2f}",
        f"{s['touch']:.2f}", f"{s['tilt'] + s['other']:.2f}",
        f"{s['timeout']:.2f}", geoms or "-",
        f"{s['tilt_deg']:.0f} ({s['tilt_deg_max']:.0f})",
        f"{s['toe_peak_n']:.0f}", f"{s['drift_m']:.2f}",
        f"{s['flight']:.2f}", f"{s['length_s']:.2f}",
        "-" if s["touch_x"] is None else f"{s['touch_x']:+.2f}",
    ])
  return table(
      ["cell", "policy", "n", "success", "fell", "of which touch",
       "tilt/bounds", "timeout", "first-touch geoms (episodes)",
       "max tilt deg: median (max)", "toe peak N", "drift m", "flight",
       "length s", "trunk x at touch m"], rows)


def static_table(results) -> str:
  rows = []
  for r in results:
    f = r["first_touch"]
    rows.append([
        f"{100 * r['riser']:.0f}", f"{r['pitch_deg']:+.0f}", r["worst"],
        f"{r['min']:+.3f}", f"{r['x_min']:+.2f}",
        "none" if f is None else f"{f['x']:+.2f}",
        "-" if f is None else ", ".join(f["geoms"]),
        "-" if f is None else f"{f['toe_x']:+.2f}",
    ])
  return table(["riser cm", "pitch deg", "worst geom", "min clearance m",
                "at trunk x m", "first touch at trunk x m",
                "touching then", "front toe x then m"], rows)


def dynamic_table(dyn, columns) -> str:
  rows = []
  for name, vals in dyn.items():
    cells = [f"{vals[c]:+.3f}" if np.isfinite(vals.get(c, np.inf)) else "-"
             for c in columns]
    if any(c != "-" for c in cells):
      rows.append([name] + cells)
  return table(["geom"] + list(columns), rows)


def budget_table(summary, num_levels) -> str:
  marks = list(summary["at_mark"])
  rows = []
  for lv in range(num_levels):
    vals = [summary["at_mark"][m][lv] for m in marks]
    if any(vals):
      rows.append([lv] + [f"{v:.2f}" for v in vals])
  return table(["level"] + [f"{m} of run" for m in marks], rows)


# ---------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------


def parse(argv):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--config", default="ascent", help="preset name or path")
  p.add_argument("--seeds", type=int, default=16)
  p.add_argument("--levels", default="all",
                 help="comma-separated curriculum levels, or 'all'")
  p.add_argument("--max-seconds", type=float, default=20.0,
                 help="episode cap (s of simulated time)")
  p.add_argument("--workers", type=int, default=2, choices=(1, 2))
  p.add_argument("--only", choices=("rollouts", "clearance", "budget"))
  p.add_argument("--ideal", action="store_true",
                 help="also run the budget model for an ideal policy")
  p.add_argument("--budget-envs", type=int, default=256)
  p.add_argument("--no-named", action="store_true",
                 help="skip the named riser x mass cells")
  p.add_argument("--json")
  args, rest = p.parse_known_args(argv)
  try:
    overrides = config.overrides_from(rest)
  except config.ConfigError as e:
    p.error(str(e))
  cfg = config.apply_overrides(config.load_preset(args.config), overrides)
  return args, cfg


def main(argv=None):
  args, cfg = parse(sys.argv[1:] if argv is None else argv)
  cc = cfg.env.curriculum
  n_levels = curriculum.num_levels(cc)
  levels = (list(range(n_levels)) if args.levels == "all"
            else [int(v) for v in args.levels.split(",")])
  t0 = time.monotonic()
  probe = Probe(cfg)
  env = probe.env
  max_steps = min(env.episode_steps,
                  int(round(args.max_seconds / cfg.env.ctrl_dt)))
  record = {"config": cfg.name, "argv": sys.argv[1:] if argv is None
            else argv, "seeds": args.seeds, "max_steps": max_steps}
  do = lambda part: args.only in (None, part)

  episodes = []
  if do("rollouts") or do("budget"):
    cells = level_cells(cfg, levels)
    if do("rollouts") and not args.no_named:
      cells += named_cells(cfg)
    episodes = rollouts(probe, cells, args.seeds, max_steps, args.workers)
    level_of = {c.name: c.level for c in cells}
    named = {c.name for c in cells if c.overrides}
    for e in episodes:
      e["level"] = None if e["cell"] in named else level_of[e["cell"]]
      e["named"] = e["cell"] in named
    print(f"rollouts: {len(episodes)} episodes in"
          f" {time.monotonic() - t0:.0f} s", file=sys.stderr)

  if do("rollouts"):
    groups = by_cell(episodes)
    print(f"\n## Rollouts ({cfg.name}, {args.seeds} seeds, cap {max_steps}"
          f" decisions, noise std {cfg.ppo.init_noise_std})\n")
    print(rollout_table(groups))
    record["rollouts"] = {f"{c} | {p}": summarize(e)
                          for (c, p), e in groups.items()}
    norm = normaliser_check(cfg, episodes)
    if norm:
      n_early, n_late = norm["samples"]
      ks = list(norm["entries"][0]["max_abs_z_after"])
      print(f"\n## Critic normaliser (brax running statistics of {n_early}"
            f" privileged observations of levels 0.."
            f"{cc.distance_levels - 1}, applied to {n_late} of the higher"
            f" levels, every {OBS_EVERY}th decision; 'after k it.': the"
            f" first counted as k x {norm['steps_per_iteration']} env steps,"
            f" then one {cfg.ppo.unroll_length}-step unroll of the second"
            " in the batch)\n")
      print(table(
          ["privileged entry", "raw range, distance levels",
           "raw range, higher levels", "std, distance levels",
           "max abs normalised"] + [f"after {k} it." for k in ks],
          [[x["index"], f"{x['early'][0]:.4g}..{x['early'][1]:.4g}",
            f"{x['late'][0]:.4g}..{x['late'][1]:.4g}", f"{x['std']:.3g}",
            f"{x['max_abs_z']:.3g}"]
           + [f"{x['max_abs_z_after'][k]:.3g}" for k in ks]
           for x in norm["entries"]]))
      record["normaliser"] = norm

  if do("clearance"):
    t1 = time.monotonic()
    xs = sweep_xs(probe)
    static = [static_sweep(probe, r, pd, xs) for r in STATIC_RISERS
              for pd in STATIC_PITCHES]
    print(f"\n## Static clearance (start stance, trunk x"
          f" {xs[0]:+.2f}..{xs[-1]:+.2f} m every {STATIC_DX} m)\n")
    print(static_table(static))
    record["clearance_static"] = static
    if episodes:
      spec = env.arena.built.spec
      x_hi = (spec.num_steps - 1) * spec.tread + NEAR_STAIRS
      stair = lambda e: e["riser"] >= stairs.MIN_STEP
      columns = {name: (lambda e, r=r: e["named"] and
                        abs(e["riser"] - r) < 1e-6)
                 for name, r in NAMED_RISERS.items() if r}
      columns["all kick levels"] = lambda e: not e["named"] and stair(e)
      columns["walls"] = lambda e: True
      dyn = dynamic_clearance(probe, episodes, columns)
      print("\n## Dynamic clearance (zero action, min over episodes, m)\n")
      print(dynamic_table(dyn, columns))
      pitches = {
          "flat cells and distance levels": lambda e, x: not stair(e),
          "stair cells, all decisions": lambda e, x: stair(e),
          f"stair cells, trunk x in [-{NEAR_STAIRS}, {x_hi:.1f}] m":
              lambda e, x: stair(e) and -NEAR_STAIRS <= x <= x_hi,
      }
      prow = []
      for name, pred in pitches.items():
        pp = pitch_percentiles(episodes, pred)
        if pp:
          prow.append([name, pp["n"], f"{pp['p5']:+.1f}",
                       f"{pp['median']:+.1f}", f"{pp['p95']:+.1f}"])
      print("\n## Trunk pitch under zero action (deg, nose up +)\n")
      print(table(["where", "decisions", "5th pct", "median", "95th pct"],
                  prow))
      record["clearance_dynamic"] = dyn
      record["pitch"] = {r[0]: r[1:] for r in prow}
    print(f"clearance: {time.monotonic() - t1:.0f} s", file=sys.stderr)

  if do("budget"):
    t1 = time.monotonic()
    decisions = int(cfg.ppo.num_timesteps // cfg.ppo.num_envs)
    sources = {}
    if levels == list(range(n_levels)):
      for pol in POLICIES:
        sources[pol] = level_tables(
            [e for e in episodes if e["policy"] == pol], levels,
            env.episode_steps)
    if args.ideal:
      sources["ideal"] = ideal_tables(cfg)
    record["budget"] = {"decisions_per_env": decisions,
                        "envs": args.budget_envs}
    print(f"\n## Curriculum budget ({decisions} decisions per env ="
          f" {decisions * cfg.env.ctrl_dt:.0f} s, {args.budget_envs}"
          f" simulated envs, not {cfg.ppo.num_envs})\n")
    for pol, (succ, length) in sources.items():
      lv = budget(cc, succ, length, decisions, args.budget_envs)
      s = budget_summary(lv, n_levels)
      record["budget"][pol] = s
      print(f"\n{pol}: fraction of the run with >= half the envs at the top"
            f" level: {s['half_at_top']:.2f}; at the top at the end:"
            f" {s['top_final']:.2f}\n")
      print(budget_table(s, n_levels))
    print(f"budget: {time.monotonic() - t1:.0f} s", file=sys.stderr)

  hz = horizon(cfg, episodes)
  record["horizon"] = hz
  print("\n## Discount horizon and reward scale\n")
  rows = [["discounting", hz["discounting"]],
          ["horizon (decisions)", f"{hz['horizon_decisions']:.0f}"],
          ["horizon (s)", f"{hz['horizon_s']:.2f}"],
          ["reward_scaling", hz["reward_scaling"]],
          ["goal after scaling", f"{hz['goal']:+.1f}"],
          ["fall after scaling", f"{hz['fall']:+.1f}"]]
  for pol in POLICIES:
    if f"dense_per_step_{pol}" in hz:
      rows.append([f"dense reward per decision after scaling, {pol}",
                   f"{hz[f'dense_per_step_{pol}']:+.4f}"])
  if "goal_discount_at_start" in hz:
    rows.append(["median decisions of a full-goal success",
                 f"{hz['full_goal_success_steps']:.0f}"])
    rows.append(["goal's discount seen from the start",
                 f"{hz['goal_discount_at_start']:.2g}"])
  print(table(["quantity", "value"], rows))
  for pol in POLICIES:
    terms = hz.get(f"terms_per_step_{pol}")
    if terms:
      print(f"\nReward terms per decision after scaling, {pol} (all"
            " rollouts, goal and fall included):\n")
      print(table(list(terms), [[f"{v:+.5f}" for v in terms.values()]]))
  print(f"total: {time.monotonic() - t0:.0f} s", file=sys.stderr)

  if args.json:
    for e in episodes:
      for k in ("pitch_deg", "x", "obs"):
        e.pop(k)
    record["episodes"] = episodes
    with open(args.json, "w", encoding="utf-8") as f:
      json.dump(record, f, indent=1)


if __name__ == "__main__":
  main()
