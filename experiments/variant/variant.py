"""The training variant against the full model (issue 17), measured.

  python experiments/variant/variant.py rollouts --config=ascent --sim cpusim \
      --out /tmp/variant/ascent_cpusim.npz
  python experiments/variant/variant.py rollouts --config=ascent \
      --sim mujoco:training --out /tmp/variant/ascent_mujoco_training.npz
  python experiments/variant/variant.py compare /tmp/variant/ascent_cpusim.npz \
      /tmp/variant/ascent_mujoco_full.npz \
      /tmp/variant/ascent_mujoco_training.npz
  python experiments/variant/variant.py solver --config=ascent

rollouts  Whole episodes of the preset at every curriculum level, zero action
          and PPO's first exploration (Gaussian noise of std
          ppo.init_noise_std, a fixed stream per seed), as the evaluator
          ends them (a trunk, chair or passenger touch is a failure). --sim
          is the evaluator's CpuSim (full model; it also records, at every
          physics step, which robot geoms touch the scene and which joint
          limits are active), or the env's jitted, vmapped step on a backend
          and physics model ("mujoco:full", "mjx:training", ...). Every sim
          starts each episode from the same reset key.
compare   Per level: success, same outcome as the first file, episode
          length, trunk path and toe force differences.
solver    One physics step with each candidate solver setting against a
          converged solve (100 Newton iterations, tolerance 1e-12), from the
          states of open-loop walking in C MuJoCo with the env's control:
          the full model with its own settings is the baseline.
"""

import argparse
import copy
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
# pylint: disable=wrong-import-position

import jax
import jax.numpy as jp
import mujoco
import numpy as np

from quadchair import chair
from quadchair import config
from quadchair import constants
from quadchair import cpu_sim
from quadchair import curriculum
from quadchair import env as env_lib
from quadchair import evaluate
from quadchair import scene
from quadchair import sensors
from quadchair import variant

# pylint: enable=wrong-import-position

POLICIES = ("zero", "noise")
HORIZONS = (0.5, 1.0, 2.0)  # s, trunk path differences up to these times
CONTACT_N = 1.0  # N, a toe in contact
# Solver settings compared by `solver`: (iterations, ls_iterations, joint
# limits on, tolerance).
SETTINGS = ((4, 8, True, 1e-8), (2, 4, True, 1e-8), (1, 4, True, 1e-8),
            (4, 8, False, 1e-8), (2, 4, False, 1e-8), (4, 8, True, 1e-6),
            (4, 8, True, 1e-4))
CONVERGED = {"iterations": 100, "ls_iterations": 50, "limits": True,
             "tolerance": 1e-12, "ls_tolerance": 1e-6}


def env_config(preset: str, sim: str, overrides=()):
  """The preset's env config for a sim, episodes ending as evaluated;
  `overrides`: [(dotted key, value)] as --config.KEY=VALUE."""
  c = config.apply_overrides(config.load_preset(preset), overrides).env
  c.termination.touch = True  # the evaluator's rule
  if sim == "cpusim":
    c.backend, c.physics_model = "mujoco", "full"
  else:
    c.backend, c.physics_model = sim.split(":")
  c.mujoco_threads = 1
  return c


def episodes(cfg, seeds: int, levels=None):
  """[(level, seed, noise std)] of a run, the same for every sim."""
  cc = cfg.env.curriculum
  levels = range(curriculum.num_levels(cc)) if levels is None else levels
  stds = (0.0, float(cfg.ppo.init_noise_std))
  return [(lv, s, std) for lv in levels for std in stds for s in range(seeds)]


def actions(eps, steps: int, size: int) -> np.ndarray:
  """(n, steps, size) actions: each seed's noise stream times its std."""
  return np.stack([
      std * np.random.default_rng(seed).standard_normal((steps, size))
      for _, seed, std in eps
  ]).astype(np.float32)


def empty_record(n: int, steps: int) -> dict:
  nan = np.full
  return {
      "length": np.zeros(n, int),  # decisions
      "outcome": np.full(n, "", "<U8"),
      "pos": nan((n, steps, 3), np.nan, np.float32),  # m, trunk, per decision
      "toe": nan((n, steps, 4, 3), np.nan, np.float32),  # N, on each toe
  }


def outcome_of(success, fell, touched, diverged, timeout) -> str:
  if success:
    return "success"
  if diverged:
    return "diverged"
  if touched:
    return "touch"
  if fell:
    return "fall"
  return "timeout" if timeout else "running"


class ContactProbe:
  """Per physics step: robot geoms touching the scene, active limits; per
  episode (`begin` starts one) the steps and first step of each."""

  def __init__(self, model: mujoco.MjModel):
    self.model = model
    scene_body = (model.body_mocapid >= 0) | (np.arange(model.nbody) == 0)
    self.scene = scene_body[model.geom_bodyid]
    self.kind = {}
    for names, kind in ((constants.TOE_GEOMS, "toe"),
                        (constants.WHEEL_GEOMS, "wheel"),
                        (constants.SHANK_GEOMS, "shank")):
      for n in names:
        self.kind[model.geom(n).id] = kind
    self.counts = {"steps": 0, "wheel": 0, "shank": 0, "limit": 0}
    self.max_toe_contacts = 0
    self.max_contacts = 0  # toes, wheels and shanks on the scene at once
    self.hist = np.zeros(17, int)  # physics steps with k such contacts
    self.limited = set()
    self.depth = {"wheel": 0.0, "shank": 0.0}  # m, deepest penetration
    self.first = []  # per episode: first physics step of a wheel, shank
    self.step = 0

  def begin(self):
    self.first.append([-1, -1])
    self.step = 0

  def __call__(self, d: mujoco.MjData):
    self.counts["steps"] += 1
    self.step += 1
    seen, toes, wheels = set(), 0, 0
    for c in d.contact[:d.ncon] if d.ncon else ():
      if c.dist >= 0:
        continue
      g = c.geom2 if self.scene[c.geom1] else c.geom1
      kind = self.kind.get(int(g))
      toes += kind == "toe"
      wheels += kind in ("wheel", "shank")
      if kind in self.depth:
        seen.add(kind)
        self.depth[kind] = max(self.depth[kind], -float(c.dist))
    for kind in seen:
      self.counts[kind] += 1
      k = 0 if kind == "wheel" else 1
      if self.first[-1][k] < 0:
        self.first[-1][k] = self.step - 1
    self.max_toe_contacts = max(self.max_toe_contacts, toes)
    self.max_contacts = max(self.max_contacts, toes + wheels)
    self.hist[min(toes + wheels, 16)] += 1
    rows = np.flatnonzero(d.efc_type[:d.nefc]
                          == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
    if rows.size:
      self.counts["limit"] += 1
      self.limited |= {self.model.joint(int(j)).name for j in d.efc_id[rows]}


def run_cpusim(preset: str, eps, steps: int, overrides=()):
  """Episodes in the evaluator's CpuSim (the full model)."""
  sim = cpu_sim.CpuSim(env_config(preset, "cpusim", overrides))
  env = sim.env
  acts = actions(eps, steps, env.action_size)
  rec = empty_record(len(eps), steps)
  probe = ContactProbe(sim.model)
  for i, (level, seed, _) in enumerate(eps):
    sim.reset(jax.random.PRNGKey(seed), level=level)
    probe.begin()
    for t in range(steps):
      _, out, _ = sim.step(acts[i, t], after_physics=probe)
      if bool(out["done"]):
        break
      rec["pos"][i, t] = sim.data.xpos[env.ids.trunk]
      rec["toe"][i, t] = sim.last_readings.toe_force
    rec["length"][i] = t + 1
    rec["outcome"][i] = outcome_of(*(bool(out[k]) for k in (
        "success", "fell", "touched", "diverged", "timeout")))
  rec["contacts"] = np.array([probe.counts[k] for k in
                              ("steps", "wheel", "shank", "limit")])
  rec["max_toe_contacts"] = np.array(probe.max_toe_contacts)
  rec["max_contacts"] = np.array(probe.max_contacts)
  rec["contact_hist"] = probe.hist
  rec["depth"] = np.array([probe.depth["wheel"], probe.depth["shank"]])
  rec["limited"] = np.array(sorted(probe.limited))
  rec["first_touch"] = np.array(probe.first)  # (n, 2) physics steps, -1 none
  return rec


def starts(env, levels, seeds):
  """Env States that begin exactly as CpuSim.reset(PRNGKey(seed), level)."""

  def start(level, seed):
    cur = curriculum.State(level, jp.int32(0), jp.int32(0))
    return env.reset_at(jax.random.PRNGKey(seed), cur)

  return jax.jit(jax.vmap(start))(jp.asarray(levels, jp.int32),
                                  jp.asarray(seeds, jp.uint32))


def run_env(preset: str, sim: str, eps, steps: int, overrides=()):
  """Episodes in the env's jitted, vmapped step (first episode per env)."""
  env = env_lib.StairEnv(env_config(preset, sim, overrides))
  acts = jp.asarray(actions(eps, steps, env.action_size))
  state = starts(env, [e[0] for e in eps], [e[1] for e in eps])
  step = jax.jit(jax.vmap(env.step))
  toe = jax.jit(jax.vmap(lambda d: env.physics.readings(d).toe_force))
  n = len(eps)
  rec = empty_record(n, steps)
  live = np.ones(n, bool)
  keys = ("success", "fall", "touch", "diverged", "timeout")
  for t in range(steps):
    state = step(state, acts[:, t])
    done = np.asarray(state.done) > 0
    ended = live & done
    going = live & ~done
    rec["pos"][going, t] = np.asarray(
        state.pipeline_state.xpos[:, env.ids.trunk])[going]
    rec["toe"][going, t] = np.asarray(toe(state.pipeline_state))[going]
    if ended.any():
      flags = {k: np.asarray(state.metrics[f"episode/{k}"]) > 0 for k in keys}
      for i in np.flatnonzero(ended):
        rec["length"][i] = t + 1
        rec["outcome"][i] = outcome_of(*(flags[k][i] for k in keys))
    live &= ~done
    if not live.any():
      break
  rec["length"][live] = steps
  rec["outcome"][live] = "running"
  return rec


# ---------------------------------------------------------------------------
# compare
# ---------------------------------------------------------------------------


def path_error(a, b, la, lb, upto: int):
  """(n,) max trunk distance (m) over the decisions both episodes ran,
  up to `upto` decisions."""
  out = np.full(len(la), np.nan)
  for i in range(len(la)):
    k = min(la[i] - 1, lb[i] - 1, upto)
    if k > 0:
      out[i] = np.max(np.linalg.norm(a[i, :k] - b[i, :k], axis=-1))
  return out


def toe_summary(toe, length):
  """Per episode: mean total vertical toe force (N), peak toe force (N),
  fraction of toe-decisions in contact."""
  mean_fz, peak, duty = [], [], []
  for i in range(len(length)):
    f = toe[i, :max(length[i] - 1, 1)]
    f = f[np.isfinite(f[:, 0, 0])]
    if not len(f):
      mean_fz.append(np.nan), peak.append(np.nan), duty.append(np.nan)
      continue
    norm = np.linalg.norm(f, axis=-1)
    mean_fz.append(np.mean(np.sum(f[..., 2], axis=-1)))
    peak.append(np.max(norm))
    duty.append(np.mean(norm > CONTACT_N))
  return np.array(mean_fz), np.array(peak), np.array(duty)


def success_gap(r, ref, sel) -> str:
  """Success gap to the reference and the evaluator's 95 % sampling
  threshold for it (quadchair.evaluate.sampling_gap), e.g. "+0.06 (0.09)"."""
  g = evaluate.sampling_gap(ref["outcome"][sel] == "success",
                            r["outcome"][sel] == "success")
  return f"{g['gap']:+.2f} ({g['threshold']:.2f})"


def compare(paths, dt: float, sim_dt: float):
  """Markdown tables: every file against the first, per level."""
  recs = [dict(np.load(p)) for p in paths]
  names = [pathlib.Path(p).stem for p in paths]
  ref = recs[0]
  levels = ref["level"]
  lines = []
  header = ("| level | sim | success | gap (95 % threshold) |"
            " same outcome | length (s) |"
            + "".join(f" path @{h:g} s (mm) |" for h in HORIZONS)
            + " path, whole (mm) | toe Fz mean (N) | toe peak (N) |"
            " toe duty |")
  lines.append(header)
  lines.append("|" + " --- |" * (header.count("|") - 1))
  for lv in np.unique(levels):
    sel = levels == lv
    for name, r in zip(names, recs):
      same = np.mean(r["outcome"][sel] == ref["outcome"][sel])
      errs = [path_error(r["pos"][sel], ref["pos"][sel], r["length"][sel],
                         ref["length"][sel], int(round(h / dt)))
              for h in HORIZONS]
      whole = path_error(r["pos"][sel], ref["pos"][sel], r["length"][sel],
                         ref["length"][sel], r["pos"].shape[1])
      fz, peak, duty = toe_summary(r["toe"][sel], r["length"][sel])
      med = lambda x: np.nanmedian(x) if np.isfinite(x).any() else np.nan
      lines.append(
          f"| L{lv} | {name} | {np.mean(r['outcome'][sel] == 'success'):.2f}"
          f" | {success_gap(r, ref, sel)} | {same:.2f} |"
          f" {np.median(r['length'][sel]) * dt:.2f} |"
          + "".join(f" {1000 * med(e):.1f} |" for e in errs)
          + f" {1000 * med(whole):.0f} | {med(fz):.0f} | {med(peak):.0f} |"
          f" {med(duty):.2f} |")
  lines.append("")
  lines.append("| sim | episodes | success | gap (95 % threshold) |"
               f" falls | same outcome as {names[0]} |"
               + "".join(f" path @{h:g} s (mm) |" for h in HORIZONS)
               + " mean toe Fz (N) | peak toe (N) |")
  lines.append("|" + " --- |" * (8 + len(HORIZONS)))
  for name, r in zip(names, recs):
    fz, peak, _ = toe_summary(r["toe"], r["length"])
    errs = [path_error(r["pos"], ref["pos"], r["length"], ref["length"],
                       int(round(h / dt))) for h in HORIZONS]
    lines.append(
        f"| {name} | {len(r['length'])} |"
        f" {np.mean(r['outcome'] == 'success'):.3f} |"
        f" {success_gap(r, ref, slice(None))} |"
        f" {np.mean(r['outcome'] == 'fall'):.3f} |"
        f" {np.mean(r['outcome'] == ref['outcome']):.3f} |"
        + "".join(f" {1000 * np.nanmedian(e):.1f} |" for e in errs)
        + f" {np.nanmedian(fz):.0f} | {np.nanmedian(peak):.0f} |")
  for name, r in zip(names, recs):
    if "contacts" in r:
      steps, wheel, shank, limit = r["contacts"]
      lines.append("")
      lines.append(
          f"{name}: {steps} physics steps; wheel on the scene in {wheel}"
          f" (deepest {1000 * r['depth'][0]:.1f} mm), shank in {shank}"
          f" (deepest {1000 * r['depth'][1]:.1f} mm); most toe contacts at"
          f" once {int(r['max_toe_contacts'])}, toe, wheel and shank"
          f" contacts {int(r['max_contacts'])}; an active joint limit in"
          f" {limit} ({', '.join(r['limited']) or 'none'})")
      hist = r["contact_hist"]
      counts = ", ".join(f"{k}: {n}" for k, n in enumerate(hist) if n)
      lines.append(f"physics steps with k toe, wheel and shank contacts: "
                   f"{counts}")
      sub = round(dt / sim_dt)  # physics steps per decision
      for k, what in enumerate(("wheel", "shank")):
        first = r["first_touch"][:, k]
        hit = first >= 0
        before_end = (r["length"] - 1) * sub - first
        lines.append(
            f"{what} touched in {hit.sum()} of {len(first)} episodes"
            f" (zero action {np.sum(hit & (r['std'] == 0))}); first touch"
            " more than 0.5 s before the episode's end in"
            f" {np.sum(hit & (before_end * sim_dt > 0.5))}")
  return "\n".join(lines)


# ---------------------------------------------------------------------------
# solver
# ---------------------------------------------------------------------------


def with_solver(model: mujoco.MjModel, iterations, ls_iterations, limits,
                tolerance, ls_tolerance=None) -> mujoco.MjModel:
  m = copy.copy(model)
  m.opt.iterations, m.opt.ls_iterations = iterations, ls_iterations
  m.opt.tolerance = tolerance
  if ls_tolerance is not None:
    m.opt.ls_tolerance = ls_tolerance
  if not limits:
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
  return m


def walk_states(env, model, layout, level, seed, std, seconds, probe):
  """Steps `model` with the env's control for `seconds` (or until the trunk
  tilts past 45 deg) and calls probe(data) before every physics step."""
  c = env.config
  ctl = cpu_sim.Controller(env)
  ids = env.ids
  d = mujoco.MjData(model)
  cur = curriculum.State(jp.int32(level), jp.int32(0), jp.int32(0))
  k_scene, k_start, k_info = jax.random.split(jax.random.PRNGKey(seed), 3)
  flight, goal, mass, dist = env.scene_params(k_scene, cur)
  scene.set_passenger_mass(model, ids, float(mass))
  mujoco.mj_resetDataKeyframe(model, d, 0)
  qpos = np.asarray(env.start_qpos(k_start, flight), np.float64)
  d.qpos[:] = qpos if layout is None else layout.to_variant_qpos(qpos)
  d.mocap_pos[:] = np.asarray(env.arena.mocap_pos(flight, goal))
  mujoco.mj_forward(model, d)
  readings = sensors.Readings(
      pos=d.xpos[ids.trunk], rot=d.xmat[ids.trunk].reshape(3, 3),
      **{k: np.zeros(1) for k in sensors.Readings._fields
         if k not in ("pos", "rot", "toe_pos")},
      toe_pos=d.xpos[list(ids.toe_bodies)])
  info = ctl.initial(k_info, cur, flight, goal, mass, dist, readings)
  noise = np.random.default_rng(seed)
  for _ in range(int(round(seconds / c.ctrl_dt))):
    action = (std * noise.standard_normal(env.action_size)).astype(np.float32)
    for _ in range(ctl.n_tg):
      ctrl, updates = ctl.control(
          info, np.float32(d.xpos[ids.trunk]),
          np.float32(d.xmat[ids.trunk]).reshape(3, 3), action,
          chair.Feedback(*map(np.float32,
                              chair.feedback(d, ctl.env.chair_plant))))
      ctrl = np.asarray(ctrl)
      d.ctrl[:] = ctrl if layout is None else layout.to_variant_ctrl(ctrl)
      for _ in range(ctl.n_sub):
        probe(d)
        mujoco.mj_step(model, d)
      info = {**info, **updates, "tg_step": info["tg_step"] + 1}
    if d.xmat[ids.trunk][8] < np.cos(np.radians(45)):
      break


class StepError:
  """qvel and toe force after one step of a setting vs a converged step."""

  def __init__(self, model, settings):
    self.model = model  # the walked model: its passenger mass is copied
    self.ref = with_solver(model, **CONVERGED)
    self.models = [with_solver(model, *s) for s in settings]
    self.toe_adr = sensors.toe_contact_addresses(model)
    self.dqvel = [[] for _ in settings]  # per step: max |dqvel| (m/s, rad/s)
    self.dtoe = [[] for _ in settings]  # per step: max |dF| over toes (N)
    self.scratch = mujoco.MjData(model)

  def toes(self, d):
    return np.stack([d.sensordata[a:a + 3] for a in self.toe_adr])

  def __call__(self, d):
    for m in [self.ref] + self.models:
      m.body_mass[:] = self.model.body_mass
      m.body_inertia[:] = self.model.body_inertia
    ref = self.scratch
    mujoco.mj_copyData(ref, self.ref, d)
    mujoco.mj_step(self.ref, ref)
    qvel, toes = ref.qvel.copy(), self.toes(ref)
    for k, m in enumerate(self.models):
      mujoco.mj_copyData(ref, m, d)
      mujoco.mj_step(m, ref)
      self.dqvel[k].append(np.max(np.abs(ref.qvel - qvel)))
      self.dtoe[k].append(np.max(np.abs(self.toes(ref) - toes)))


def solver_study(preset: str, seeds: int, seconds: float):
  cfg = config.load_preset(preset)
  lines = ["| model | iterations | ls_iterations | limits | tolerance |"
           " dqvel p50 | dqvel p99 | dqvel max | dtoe p50 (N) |"
           " dtoe p99 (N) | dtoe max (N) |", "|" + " --- |" * 11]
  for pm in variant.MODELS:
    c = env_config(preset, f"mujoco:{pm}")
    env = env_lib.StairEnv(c)
    model = env.physics.mj_model
    layout = None if pm == "full" else variant.load(
        c.stairs.to_dict(), c.task, c.chair)[1]
    settings = SETTINGS if pm == "training" else SETTINGS[:1]
    err = StepError(model, settings)
    for level in (0, curriculum.num_levels(c.curriculum) - 1):
      for seed in range(seeds):
        for std in (0.0, float(cfg.ppo.init_noise_std)):
          walk_states(env, model, layout, level, seed, std, seconds, err)
    for s, dq, dt in zip(settings, err.dqvel, err.dtoe):
      q, f = np.percentile(dq, [50, 99]), np.percentile(dt, [50, 99])
      lines.append(f"| {pm} | {s[0]} | {s[1]} | {'on' if s[2] else 'off'} |"
                   f" {s[3]:g} | {q[0]:.1e} | {q[1]:.1e} | {np.max(dq):.1e} |"
                   f" {f[0]:.2f} | {f[1]:.1f} | {np.max(dt):.0f} |")
  return "\n".join(lines)


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("command", choices=("rollouts", "compare", "solver"))
  p.add_argument("files", nargs="*", help="compare: .npz files, ref first")
  p.add_argument("--config", default="ascent", help="preset")
  p.add_argument("--sim", default="cpusim")
  p.add_argument("--seeds", type=int, default=8)
  p.add_argument("--levels", type=int, nargs="*", default=None)
  p.add_argument("--max-seconds", type=float, default=None,
                 help="cap episodes (default: the env's time limit)")
  p.add_argument("--seconds", type=float, default=3.0, help="solver: walk")
  p.add_argument("--out", type=pathlib.Path)
  p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                 help="config overrides, e.g. env.chair.recline=0")
  args = p.parse_args(argv)
  overrides = [tuple(kv.split("=", 1)) for kv in args.set]
  if args.command == "compare":
    c = env_lib.default_config()
    print(compare(args.files, c.ctrl_dt, c.sim_dt))
    return
  if args.command == "solver":
    print(solver_study(args.config, args.seeds, args.seconds))
    return
  eps = episodes(config.load_preset(args.config), args.seeds, args.levels)
  env_cfg = env_config(args.config, "cpusim")
  limit = args.max_seconds or env_cfg.episode_length_s
  steps = int(round(limit / env_cfg.ctrl_dt))
  if args.sim == "cpusim":
    rec = run_cpusim(args.config, eps, steps, overrides)
  else:
    rec = run_env(args.config, args.sim, eps, steps, overrides)
  rec["level"] = np.array([e[0] for e in eps])
  rec["std"] = np.array([e[2] for e in eps])
  args.out.parent.mkdir(parents=True, exist_ok=True)
  np.savez_compressed(args.out, **rec)
  done = {str(k): int(np.sum(rec["outcome"] == k))
          for k in np.unique(rec["outcome"])}
  print(f"{args.sim}: {len(eps)} episodes {done} -> {args.out}")


if __name__ == "__main__":
  main()
