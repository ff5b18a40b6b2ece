"""Train a stair policy: `python -m quadchair.train --config=ascent`.

  --config=NAME|PATH     preset in experiments/configs (listed under
                         --config above) or a .py file with get_config()
  --config.KEY=VALUE     override any config field, e.g.
                         --config.ppo.num_timesteps=2e7
                         --config.env.curriculum.enabled=false
  --workdir DIR          checkpoints, metrics.jsonl, TensorBoard (default
                         runs/<preset name>)
  --resume               continue the latest checkpoint in --workdir
  --init-from POLICY     start a new run from an exported policy's (or a
                         checkpoint's) normaliser, policy and value: a
                         fine-tune under a new preset; fresh optimiser,
                         envs and curriculum
  --print-config         print the resolved config (JSON) and exit

Ctrl-C or SIGTERM finishes the current PPO iteration, writes a checkpoint
and exits. A workdir that already holds checkpoints is never overwritten:
resume it or choose another.
"""

import argparse
import json
import math
import os
import pathlib
import signal
import sys
import time

# Quieten MJX's optional-backend probe before it is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import jax  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position
import tqdm  # pylint: disable=wrong-import-position

from quadchair import checkpoint  # pylint: disable=wrong-import-position
from quadchair import config as config_lib  # pylint: disable=wrong-import-position
from quadchair import navigation  # pylint: disable=wrong-import-position
from quadchair import scene  # pylint: disable=wrong-import-position
from quadchair import stairs  # pylint: disable=wrong-import-position

# Keys that may differ between a checkpoint's config and a resumed run.
# The chair's controller settings (the policy commands no chair joint, so
# observation and action stay as they were) may change too: a fine-tune of
# a policy under a new chair rule or seat suspension (a saved env state that
# no longer fits restarts the envs).
CHAIR_RULE = ("env.chair.tilt_leveling", "env.chair.pitch_filter_tau",
              "env.chair.tilt_skyhook", "env.chair.recline",
              "env.chair.suspension.")
# The PPO layout may change too (a CPU run resumed with the GPU layout).
LAYOUT_KEYS = ("ppo.batch_size", "ppo.num_minibatches",
               "ppo.num_updates_per_batch", "ppo.learning_rate_schedule",
               "ppo.desired_kl", "ppo.min_learning_rate",
               "ppo.max_learning_rate", "ppo.stagger_start")
# What success means (env.arrival) may change too: a run started under
# the paper's entry rule goes on under it, or switches to arrival. So may
# the staircases drawn (env.mix, and the preset's name with it): a policy
# fine-tuned on a staircase mix.
RESUMABLE_CHANGES = ("ppo.num_timesteps", "train.", "env.mujoco_threads",
                     "cpu.", "env.reward.scales.", "env.arrival",
                     "ppo.entropy_cost", "name") + LAYOUT_KEYS + CHAIR_RULE
# Of those, the ones that change what is learnt: printed on resume.
PRINTED_CHANGES = ("env.reward.scales.", "env.arrival", "ppo.entropy_cost",
                   "ppo.num_updates_per_batch", "env.mix",
                   "ppo.learning_rate_schedule") + CHAIR_RULE
# Keys whose change resumes the policy on fresh envs (another backend,
# another env count, another scene: the saved env state does not fit).
FRESH_ENV_CHANGES = ("env.backend", "ppo.num_envs", "ppo.max_devices",
                     "env.mix")


class Stop:
  """Set by SIGINT/SIGTERM; a second Ctrl-C aborts at once."""

  def __init__(self):
    self.requested = False

  def __call__(self, signum, frame):
    del frame
    if self.requested and signum == signal.SIGINT:
      raise KeyboardInterrupt
    self.requested = True
    print(f"\n{signal.Signals(signum).name}: finishing this iteration, then"
          " writing a checkpoint", file=sys.stderr, flush=True)


def parse_args(argv):
  first, rest_of_doc = __doc__.split("\n", 1)
  p = argparse.ArgumentParser(
      prog="python -m quadchair.train", description=first,
      formatter_class=argparse.RawDescriptionHelpFormatter,
      epilog=rest_of_doc, allow_abbrev=False,
  )
  p.add_argument("--config", default="ascent",
                 help=f"preset ({', '.join(config_lib.presets())}) or a .py"
                 " file with get_config() (default: ascent)")
  p.add_argument("--workdir", type=pathlib.Path, default=None,
                 help="where checkpoints and logs go (default: runs/NAME)")
  p.add_argument("--resume", action="store_true",
                 help="continue the latest checkpoint in --workdir")
  p.add_argument("--init-from", type=pathlib.Path, default=None,
                 metavar="POLICY",
                 help="start from this exported policy or checkpoint's"
                 " parameters (a fine-tune; not with --resume)")
  p.add_argument("--no-progress", action="store_true",
                 help="no progress bar (logs still go to metrics.jsonl)")
  p.add_argument("--print-config", action="store_true",
                 help="print the resolved config (JSON) and exit")
  args, rest = p.parse_known_args(argv)
  if args.resume and args.init_from:
    raise config_lib.ConfigError(
        "--init-from starts a new run and --resume continues one: give one")
  return args, config_lib.overrides_from(rest)


def _diff(a: dict, b: dict, prefix=""):
  keys = set(a) | set(b)
  for k in sorted(keys):
    va, vb = a.get(k), b.get(k)
    key = f"{prefix}{k}"
    if isinstance(va, dict) and isinstance(vb, dict):
      yield from _diff(va, vb, key + ".")
    elif _norm(va) != _norm(vb):
      yield key, va, vb


def _norm(v):
  return list(v) if isinstance(v, tuple) else v


class Logger:
  """metrics.jsonl plus TensorBoard event files."""

  def __init__(self, workdir: pathlib.Path, tensorboard: bool):
    self._file = open(workdir / "metrics.jsonl", "a", encoding="utf-8")
    self._tb = None
    if tensorboard:
      import tensorboardX  # pylint: disable=import-outside-toplevel

      self._tb = tensorboardX.SummaryWriter(str(workdir / "tb"))

  def write(self, step: int, record: dict):
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
             for k, v in record.items()}
    self._file.write(json.dumps({"env_steps": step, **clean}) + "\n")
    self._file.flush()
    if self._tb:
      for k, v in record.items():
        if isinstance(v, (int, float)) and math.isfinite(v):
          self._tb.add_scalar(k, v, step)
      self._tb.flush()

  def close(self):
    self._file.close()
    if self._tb:
      self._tb.close()


def resolve_hardware(cfg, platform: str, explicit: set[str]):
  """The config this machine runs: a concrete physics backend and, on a
  CPU, the preset's CPU layout (`cfg.cpu`) for the PPO fields the command
  line did not set. Returns (config, the PPO fields changed)."""
  from quadchair import physics  # pylint: disable=import-outside-toplevel

  cfg = config_lib.apply_overrides(cfg, [])  # a copy
  cfg.env.backend = physics.resolve(cfg.env.backend, platform)
  changed = []
  # An env count given on the command line asks for the preset's own
  # layout at that size (e.g. a GPU layout's 4096 envs on a CPU).
  if platform == "cpu" and "ppo.num_envs" not in explicit:
    for key, value in cfg.cpu.items():
      if value and f"ppo.{key}" not in explicit and cfg.ppo[key] != value:
        cfg.ppo[key] = value
        changed.append(f"ppo.{key}={value}")
  return cfg, changed


def _banner(cfg, trainer, env, layout_changes):
  devices = trainer.devices
  where = f"{len(devices)} x {devices[0].platform.upper()}"
  where += f" ({devices[0].device_kind})"
  physics = env.physics
  sim = ("MJX" if physics.name == "mjx" else
         f"C MuJoCo on {physics.nthread} thread"
         + ("s" if physics.nthread > 1 else ""))
  print(f"quadchair.train: {cfg.name}, {cfg.ppo.num_timesteps:,} env steps,"
        f" {cfg.ppo.num_envs} envs, physics {sim} (env.backend="
        f"{physics.name}), on {where}", flush=True)
  if layout_changes:
    print("no GPU: using the preset's CPU layout " + ", ".join(layout_changes)
          + " (set any of them with --config.ppo.KEY=VALUE)", flush=True)
  print("compiling the training step (a few minutes the first time)...",
        flush=True)


def _check_memory(cfg, env) -> None:
  """One line instead of an out-of-memory crash when a C MuJoCo batch and
  its PPO rollouts cannot fit this machine's RAM (estimate)."""
  from quadchair import physics  # pylint: disable=import-outside-toplevel
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  if env.physics.name != "mujoco":
    return
  obs = sum(int(np.prod(s)) for s in env.observation_size.values())
  per_transition = 4 * (2 * obs + 4 * env.action_size + 8)  # float32
  need = (cfg.ppo.num_envs * env.physics.bytes_per_env()
          + ppo.steps_per_iteration(cfg.ppo) * per_transition)
  have = physics.physical_memory()
  if need > 0.8 * have:
    fit = int(cfg.ppo.num_envs * 0.8 * have / need)
    raise config_lib.ConfigError(
        f"ppo.num_envs={cfg.ppo.num_envs} with batch"
        f" {ppo.batch_size(cfg.ppo)} x"
        f" {cfg.ppo.num_minibatches} needs about {need / 2**30:.1f} GiB on the"
        f" C MuJoCo backend, this machine has {have / 2**30:.1f} GiB: use at"
        f" most ~{fit} envs (and a batch to match)"
    )


class Learnt:
  """The stop rule (`train.stop_top_success`): True once the curriculum
  table's top-level success rate has been at least the threshold, every
  level below passed and the top holding enough episodes, for
  `stop_iterations` PPO iterations in a row."""

  def __init__(self, cfg):
    self.threshold = cfg.train.stop_top_success
    self.iterations = cfg.train.stop_iterations
    self.min_episodes = cfg.env.curriculum.min_episodes
    self.top = _num_levels(cfg) - 1
    self.streak = 0

  def __call__(self, metrics: dict) -> bool:
    get = lambda k: metrics.get(k, math.nan)
    ok = (self.threshold > 0
          and get("curriculum/top_success") >= self.threshold
          and get("curriculum/top_episodes") >= self.min_episodes
          and get("curriculum/frontier") >= self.top - 1e-3)
    self.streak = self.streak + 1 if ok else 0
    return self.streak >= self.iterations


class Exams:
  """When the trainer sits an exam (quadchair/exam.py) and whether one
  passed: every `train.exam_every_steps` env steps once the curriculum's
  frontier reaches `train.exam_from_frontier` (at once when it does)."""

  def __init__(self, cfg, trainer):
    self.cfg, self.make_policy = cfg, trainer.make_policy
    t = cfg.train
    self.every, self.gate = t.exam_every_steps, t.exam_from_frontier
    self.threshold = t.stop_exam_success
    self.exam = None  # built for the first exam
    self.last = None
    self.passed = None  # the passing exam's success rate

  def __call__(self, steps: int, metrics: dict, train) -> dict:
    """The `exam/*` metrics of an exam due now ({} if none is)."""
    from quadchair import exam  # pylint: disable=import-outside-toplevel
    from quadchair import ppo  # pylint: disable=import-outside-toplevel

    # Without a frontier (the ladder, no curriculum) exams start at once.
    frontier = metrics.get("curriculum/frontier", math.inf)
    if (not self.every or frontier < self.gate - 1e-3
        or (self.last is not None and steps - self.last < self.every)):
      return {}
    if self.exam is None:
      self.exam = exam.Exam(self.cfg, self.make_policy,
                            self.cfg.train.exam_episodes)
    self.last = steps
    out = self.exam(ppo.policy_params(ppo.unreplicate(train)), seed=steps)
    print(f"exam at {steps:,} env steps: success {out['exam/success']:.3f}"
          f" over {self.exam.episodes} episodes at full difficulty (falls"
          f" {out['exam/falls']:.3f}, touches {out['exam/touches']:.3f})",
          flush=True)
    if self.threshold and out["exam/success"] >= self.threshold:
      self.passed = out["exam/success"]
    return out


def _num_levels(cfg) -> int:
  from quadchair import curriculum  # pylint: disable=import-outside-toplevel

  return curriculum.num_levels(cfg.env.curriculum)


def _memory_line() -> str:
  """The first device's peak memory so far (where JAX reports it: GPUs)."""
  stats = jax.local_devices()[0].memory_stats() or {}
  peak = stats.get("peak_bytes_in_use")
  return f", peak device memory {peak / 2**30:.1f} GiB" if peak else ""


def _eta_line(steps_done, total, sps) -> str:
  left = max(total - steps_done, 0) / max(sps, 1e-9)
  if left > 3600:
    return f"{left / 3600:.1f} h"
  return f"{left / 60:.0f} min" if left > 60 else f"{left:.0f} s"


def run(argv=None):
  try:
    return main(sys.argv[1:] if argv is None else argv)
  except (config_lib.ConfigError, checkpoint.CheckpointError,
          stairs.StairError, scene.ModelError,
          navigation.NavigationError) as e:
    print(f"error: {e}", file=sys.stderr)
    return 2


def main(argv) -> int:
  args, overrides = parse_args(argv)
  cfg = config_lib.apply_overrides(config_lib.load_preset(args.config),
                                   overrides)
  platform = jax.local_devices()[0].platform
  cfg, layout_changes = resolve_hardware(cfg, platform,
                                         {k for k, _ in overrides})
  if args.print_config:
    print(json.dumps(cfg.to_dict(), indent=1))
    return 0
  workdir = (args.workdir or pathlib.Path("runs") / cfg.name).absolute()
  n_dev = len(jax.local_devices())
  if cfg.ppo.max_devices:
    n_dev = min(n_dev, cfg.ppo.max_devices)
  config_lib.validate(cfg, n_dev)
  mngr, resume_step, meta = _open_workdir(workdir, cfg, args.resume)

  # Heavy imports and model compilation only after the cheap checks.
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  env = env_lib.StairEnv(cfg.env)
  _check_memory(cfg, env)
  trainer = ppo.Trainer(env, cfg.ppo)
  _banner(cfg, trainer, env, layout_changes)
  obs_size = {k: list(v) for k, v in env.observation_size.items()}
  if meta is not None and (meta["observation_size"] != obs_size
                           or meta["action_size"] != env.action_size):
    raise checkpoint.CheckpointError(
        f"--resume: checkpoint has observation sizes"
        f" {meta['observation_size']} / action size {meta['action_size']},"
        f" the env now has {obs_size} / {env.action_size}"
    )
  base_meta = {
      "config": cfg.to_dict(),
      "observation_size": obs_size,
      "action_size": env.action_size,
      "device_count": n_dev,
      "task": cfg.env.task,
      "state_layout": LAYOUT,
  }

  t0 = time.monotonic()
  if resume_step is None:
    run_state = trainer.init(cfg.ppo.seed)
    if args.init_from:
      run_state, steps_before = _init_from(trainer, run_state, args.init_from,
                                           obs_size, env.action_size)
      base_meta["init_from"] = {"path": str(args.init_from),
                                "env_steps": steps_before}
  else:
    run_state = _restore(trainer, mngr, resume_step, meta, cfg, n_dev)
    if "init_from" in meta:  # a fine-tune stays one
      base_meta["init_from"] = meta["init_from"]
    print(f"resumed {workdir} at {resume_step:,} env steps", flush=True)
  (workdir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=1))

  def save(state, step):
    policy = ppo.policy_params(ppo.unreplicate(state.train))
    env_state = state.env if cfg.train.checkpoint_env else None
    checkpoint.save(mngr, step, _to_save(state), policy,
                    {**base_meta, "has_env_state": env_state is not None},
                    env=env_state)

  result = _train(trainer, run_state, cfg, workdir, save, t0,
                  progress=not args.no_progress, steps=resume_step or 0)
  _finish(cfg, workdir, result, t0)
  return 0


def _open_workdir(workdir: pathlib.Path, cfg, resume: bool):
  """The checkpoint manager, and the step and meta to resume (or None)."""
  ckpt_dir = workdir / "checkpoints"
  has_ckpt = ckpt_dir.is_dir() and any(ckpt_dir.iterdir())
  if has_ckpt and not resume:
    raise config_lib.ConfigError(
        f"{workdir} already holds checkpoints: add --resume to continue, or"
        " pick a new --workdir"
    )
  if resume and not has_ckpt:
    raise checkpoint.CheckpointError(
        f"--resume: no checkpoint in {ckpt_dir}; drop --resume to start"
    )
  workdir.mkdir(parents=True, exist_ok=True)
  mngr = checkpoint.manager(ckpt_dir, cfg.train.keep_checkpoints)
  if not resume:
    return mngr, None, None
  step = mngr.latest_step()
  if step is None:
    raise checkpoint.CheckpointError(
        f"--resume: {ckpt_dir} holds no finished checkpoint (only partial"
        " ones); start a new --workdir"
    )
  meta = checkpoint.read_meta(mngr, step)
  default = config_lib.base_config(cfg.env.task).to_dict()
  # A checkpoint from before arrival (issue 29) succeeded on entry: the
  # switch to arrival, a change of task, is printed like any other.
  diffs = [(k, a, b) for k, a, b in _diff(meta["config"], cfg.to_dict())
           if k.startswith("env.arrival")
           or not _added_since(k, a, b, meta["config"], default)]
  changed = [d for d in diffs
             if not d[0].startswith(RESUMABLE_CHANGES + FRESH_ENV_CHANGES)]
  for k, a, b in diffs:
    if k.startswith(PRINTED_CHANGES):
      print(f"resume: {k} {a!r} -> {b!r}", flush=True)
  if changed:
    k, a, b = changed[0]
    raise checkpoint.CheckpointError(
        f"--resume: config differs from the checkpoint's at {k} ({a!r} in"
        f" the checkpoint, {b!r} now); resume with the same preset and"
        " overrides"
    )
  return mngr, step, meta


# meta["state_layout"] now: the optimiser state holds its learning rate.
LAYOUT = "state=curriculum,key,train;env;lr"

def _added_since(key: str, old, new, saved: dict, default: dict) -> bool:
  """True for a field the checkpoint's config predates, now at its default
  (new features default to the old behaviour)."""
  node_saved, node_default = saved, default
  *parents, leaf = key.split(".")
  for p in parents:
    node_saved = node_saved.get(p, {}) if isinstance(node_saved, dict) else {}
    node_default = (node_default.get(p, {}) if isinstance(node_default, dict)
                    else {})
  del old
  return (leaf not in node_saved and isinstance(node_default, dict)
          and leaf in node_default and _norm(node_default[leaf]) == _norm(new))


def _curriculum_of(env_state):
  from quadchair import curriculum  # pylint: disable=import-outside-toplevel

  info = env_state.info
  return curriculum.State(info["level"], info["history"], info["count"])


def _table_of(env_state):
  """The population's curriculum table (the same in every env: env 0's)."""
  return jax.tree_util.tree_map(lambda x: np.asarray(x)[0, 0],
                                env_state.info["cur_table"])


def _to_save(run_state) -> dict:
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  return {
      "train": ppo.unreplicate(run_state.train),
      "key": run_state.key,
      "curriculum": _curriculum_of(run_state.env),
      "curriculum_table": _table_of(run_state.env),
  }


def _init_from(trainer, run_state, path: pathlib.Path, obs_size: dict,
               action_size: int):
  """(`run_state` with the normaliser, policy and value of the policy at
  `path` and an optimiser state fresh for them, that policy's env steps)."""
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  _, (normaliser, policy, value), meta = checkpoint.load_policy(path)
  if (meta["observation_size"] != obs_size
      or meta["action_size"] != action_size):
    raise checkpoint.CheckpointError(
        f"--init-from {path}: its observation sizes"
        f" {meta['observation_size']} / action size {meta['action_size']}"
        f" do not fit this env's {obs_size} / {action_size}")
  train = ppo.unreplicate(run_state.train)
  params = train.params.replace(policy=policy, value=value)
  same = lambda a, b: (jax.tree_util.tree_structure(a)
                       == jax.tree_util.tree_structure(b) and all(
                           np.shape(x) == np.shape(y) for x, y in zip(
                               jax.tree_util.tree_leaves(a),
                               jax.tree_util.tree_leaves(b))))
  if not (same(params, train.params)
          and same(normaliser, train.normalizer_params)):
    raise checkpoint.CheckpointError(
        f"--init-from {path}: its networks differ from this config's"
        " (ppo.policy_hidden_layer_sizes / value_hidden_layer_sizes): use"
        " the policy's own sizes")
  train = train.replace(params=params, normalizer_params=normaliser,
                        optimizer_state=trainer.optimizer.init(params))
  print(f"initialised from {path} (its {meta.get('env_steps', '?')} env"
        " steps; fresh optimiser, envs and curriculum)", flush=True)
  return (run_state._replace(train=trainer.replicate(train)),
          meta.get("env_steps"))


def _restore(trainer, mngr, step: int, meta: dict, cfg, n_dev: int):
  """The run state saved at `step`: exactly, when the checkpoint holds the
  env state of the same backend, env count and devices; else its policy,
  optimiser, normaliser and iteration on fresh envs at the saved
  curriculum levels (drawn from the saved envs' levels when the env count
  differs, e.g. a CPU run of 256 envs resumed on a GPU with 1024)."""
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  fresh = trainer.init(cfg.ppo.seed)
  if meta.get("state_layout") != LAYOUT:
    raise checkpoint.CheckpointError(
        "--resume: this checkpoint was written by an older quadchair"
        f" (state layout {meta.get('state_layout')!r}); start a new --workdir"
    )
  saved_cfg = meta["config"]
  _check_same_table(saved_cfg["env"], cfg.env)
  d_saved = meta["device_count"]
  same_envs = (saved_cfg["ppo"]["num_envs"] == cfg.ppo.num_envs
               and d_saved == n_dev)
  exact = (meta.get("has_env_state") and same_envs
           and saved_cfg["env"].get("backend") == cfg.env.backend)
  per_dev = saved_cfg["ppo"]["num_envs"] // d_saved
  like = lambda x, shape: np.zeros(shape, np.asarray(x).dtype)
  saved = checkpoint.restore_state(mngr, step, {
      "train": ppo.unreplicate(fresh.train),
      "key": like(fresh.key, (d_saved,) + fresh.key.shape[1:]),
      "curriculum": jax.tree_util.tree_map(
          lambda x: like(x, (d_saved, per_dev)), _curriculum_of(fresh.env)),
      "curriculum_table": _table_of(fresh.env),
  })
  train = trainer.replicate(saved["train"])
  if exact:
    try:
      env_state = checkpoint.restore_state(mngr, step, fresh.env, item="env")
      return ppo.strong(ppo.Run(
          train=train,
          env=trainer.shard(list(_split(env_state, n_dev))),
          key=trainer.shard(list(saved["key"])),
      ))
    except checkpoint.CheckpointError as e:  # the env state's layout changed
      print(f"resume: the saved env state does not fit this env ({e});"
            " restarting the envs", flush=True)
  levels = saved["curriculum"]
  if not same_envs:
    levels = resample_levels(levels, n_dev, cfg.ppo.num_envs // n_dev,
                             seed=cfg.ppo.seed + int(step))
  restarted = trainer.init(cfg.ppo.seed + int(step), levels=levels,
                           table=saved["curriculum_table"])
  print("resuming the policy on fresh envs (the checkpoint holds no env"
        " state that fits this backend / env count / device count / env);"
        + (" curriculum levels kept" if same_envs else
           f" curriculum levels drawn from the saved {d_saved * per_dev}"
           " envs'") + "; the population's level table kept ("
        f"{float(np.sum(saved['curriculum_table'].episodes)):.0f} recent"
        " episodes)", flush=True)
  return ppo.strong(restarted._replace(train=train))


def _check_same_table(saved_env, env) -> None:
  """A saved curriculum table fits this run only if it has the same rows
  (one, or one per staircase of the same mix)."""
  rows = lambda e: (tuple(e["mix"]["stairs"])
                    if e["curriculum"].get("by_stairs", False) else ())
  if rows(saved_env) != rows(env):
    raise checkpoint.CheckpointError(
        "--resume: the checkpoint's curriculum table has rows"
        f" {rows(saved_env) or '(one for all staircases)'}, this run's"
        f" {rows(env) or '(one for all staircases)'}: resume with the saved"
        " env.curriculum.by_stairs and env.mix.stairs, or start a new"
        " --workdir (--init-from keeps the policy)")


def resample_levels(levels, devices: int, per_device: int, seed: int):
  """Curriculum states for `devices` x `per_device` envs, each a saved
  env's level (drawn with replacement) with an empty outcome window, so the
  new batch keeps the saved distribution over levels."""
  from quadchair import curriculum  # pylint: disable=import-outside-toplevel

  flat = np.asarray(levels.level).reshape(-1)
  rng = np.random.default_rng(seed)
  level = rng.choice(flat, size=(devices, per_device)).astype(flat.dtype)
  history = np.zeros((devices, per_device)
                     + np.asarray(levels.history).shape[2:],
                     np.asarray(levels.history).dtype)
  count = np.zeros((devices, per_device), np.asarray(levels.count).dtype)
  return curriculum.State(level, history, count)


def _train(trainer, run_state, cfg, workdir, save, t0, progress: bool,
           steps: int = 0):
  """PPO iterations from `steps` env steps (a resumed checkpoint's) until
  num_timesteps or a stop signal; checkpoints."""
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  per_iter = trainer.steps_per_iteration
  total = cfg.ppo.num_timesteps
  logger = Logger(workdir, cfg.train.tensorboard)
  stop = Stop()
  old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
  bar = tqdm.tqdm(total=total, initial=steps, unit="step", unit_scale=True,
                  disable=not progress, dynamic_ncols=True)
  last_ckpt = steps
  recent_success = []
  compile_s = None
  t_train = 0.0
  learnt = Learnt(cfg)
  exams = Exams(cfg, trainer)
  learnt_at = None
  top = {}  # the last iteration's top-level share and success
  try:
    while steps < total and not stop.requested and learnt_at is None:
      t = time.monotonic()
      train, env_state, key, (sums, losses) = trainer.iteration(
          run_state.train, run_state.env, run_state.key
      )
      run_state = ppo.Run(train, env_state, key)
      metrics = trainer.summarize(sums, losses)
      dt = time.monotonic() - t
      steps += per_iter
      sps = per_iter / dt
      if compile_s is None:
        compile_s = time.monotonic() - t0
        print(f"compiled and ran the first iteration in {compile_s:.0f} s"
              + _memory_line(), flush=True)
      else:
        t_train += dt
        if t_train == dt:  # the first iteration without compilation
          stop_rule = (" (or less: the run stops once its task is learnt)"
                       if cfg.train.stop_top_success else "")
          print(f"measured {sps:,.0f} env steps/s: {total - steps:,} steps"
                f" to go, about {_eta_line(steps, total, sps)}{stop_rule}",
                flush=True)
      metrics.update({
          "time/sps": sps,
          "time/wall": time.monotonic() - t0,
          "time/compile": compile_s,
          "iteration": int(np.asarray(train.iteration)[0]),
      })
      if math.isfinite(metrics.get("episode/success", math.nan)):
        recent_success = (recent_success + [metrics["episode/success"]])[-10:]
      top = {k: metrics[k] for k in ("curriculum/top_share",
                                     "curriculum/top_success")
             if k in metrics}
      metrics.update(exams(steps, metrics, run_state.train))
      if learnt(metrics) or exams.passed is not None:
        learnt_at = steps
      if (metrics["iteration"] % cfg.train.log_every_iterations == 0
          or learnt_at is not None or "exam/success" in metrics):
        logger.write(steps, metrics)
      bar.update(per_iter)
      bar.set_postfix(
          sps=f"{sps:,.0f}",
          success=f"{metrics.get('episode/success', math.nan):.2f}",
          top=f"{metrics.get('curriculum/top_share', 0.0):.2f}",
          top_success=f"{metrics.get('curriculum/top_success', 0.0):.2f}",
          refresh=False,
      )
      if steps - last_ckpt >= cfg.train.checkpoint_every_steps:
        save(run_state, steps)
        last_ckpt = steps
    if steps != last_ckpt:
      save(run_state, steps)
  finally:
    bar.close()
    logger.close()
    for s, h in old.items():
      signal.signal(s, h)
  final = float(np.mean(recent_success)) if recent_success else math.nan
  return {
      "env_steps": steps,
      "final_training_success": final,
      "compile_s": compile_s,
      "train_s": t_train,
      "stopped_early": stop.requested and steps < total,
      "learnt_at_env_steps": learnt_at,
      "exam_success": exams.passed,
      "top_share": top.get("curriculum/top_share"),
      "top_success": top.get("curriculum/top_success"),
  }


def _finish(cfg, workdir: pathlib.Path, result: dict, t0: float):
  steps = result["env_steps"]
  summary = {
      "preset": cfg.name,
      "env_steps": steps,
      "checkpoint": str(workdir / "checkpoints" / str(steps)),
      **{k: v for k, v in result.items() if k != "env_steps"},
  }
  policy = None
  if not result["stopped_early"]:  # a finished run is exported
    policy = workdir / "policy"
    _, params, meta = checkpoint.load_policy(workdir)
    checkpoint.export_policy(policy, params, meta, overwrite=True)
    summary["policy"] = str(policy)
  (workdir / "summary.json").write_text(json.dumps(summary, indent=1))
  print(f"\ndone: {steps:,} env steps in {time.monotonic() - t0:.0f} s"
        f" (compile {result['compile_s'] or 0:.0f} s); checkpoint"
        f" {summary['checkpoint']}")
  if result["exam_success"] is not None:
    print(f"task learnt: exam success {result['exam_success']:.3f} >="
          f" {cfg.train.stop_exam_success} over {cfg.train.exam_episodes}"
          " episodes at full difficulty")
  elif result["learnt_at_env_steps"] is not None:
    print(f"task learnt: top-level training success >="
          f" {cfg.train.stop_top_success} for {cfg.train.stop_iterations}"
          f" iterations (top share {result['top_share']:.2f}, success"
          f" {result['top_success']:.2f})")
  print("training success rate (last iterations):"
        f" {result['final_training_success']:.3f}")
  if policy is not None:
    print(f"exported the policy to {policy}")
  print(f"evaluate: python -m quadchair.evaluate {policy or workdir} --task"
        f" {cfg.env.task} --episodes 100")


def _split(tree, n):
  """Yields n per-device slices of a [devices, ...] tree."""
  for i in range(n):
    yield jax.tree_util.tree_map(lambda x, i=i: x[i], tree)


if __name__ == "__main__":
  sys.exit(run())
