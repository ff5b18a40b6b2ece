"""Train a stair policy: `python -m quadchair.train --config=ascent`.

  --config=NAME|PATH     preset in experiments/configs (listed under
                         --config above) or a .py file with get_config()
  --config.KEY=VALUE     override any config field, e.g.
                         --config.ppo.num_timesteps=2e7
                         --config.env.curriculum.enabled=false
  --workdir DIR          checkpoints, metrics.jsonl, TensorBoard (default
                         runs/<preset name>)
  --resume               continue the latest checkpoint in --workdir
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
RESUMABLE_CHANGES = ("ppo.num_timesteps", "train.")
# Rough CPU throughput of the full env (env steps/s on 2 cores) for the
# start-up estimate; the measured rate replaces it after one iteration.
CPU_STEPS_PER_S = 300.0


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
  p.add_argument("--no-progress", action="store_true",
                 help="no progress bar (logs still go to metrics.jsonl)")
  p.add_argument("--print-config", action="store_true",
                 help="print the resolved config (JSON) and exit")
  args, rest = p.parse_known_args(argv)
  overrides = []
  for a in rest:
    if a.startswith("--config."):
      overrides.append(config_lib.split_override(a))
    else:
      raise config_lib.ConfigError(f"unknown argument {a!r}; see --help")
  return args, overrides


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


def _banner(cfg, trainer, on_cpu: bool):
  steps = cfg.ppo.num_timesteps
  devices = trainer.devices
  print(f"quadchair.train: {cfg.name}, {steps:,} env steps,"
        f" {cfg.ppo.num_envs} envs on {len(devices)} x"
        f" {devices[0].platform.upper()} ({devices[0].device_kind})",
        flush=True)
  if on_cpu and steps > 2_000_000:
    hours = steps / CPU_STEPS_PER_S / 3600
    print(
        f"WARNING: no GPU found. The '{cfg.name}' preset needs {steps:,} env"
        f" steps, roughly {hours:.0f} h on this CPU (about"
        f" {CPU_STEPS_PER_S:.0f} env steps/s). Use a GPU, or "
        + ("lower --config.ppo.num_timesteps." if cfg.name == "smoke" else
           "try `--config=smoke`, which trains on 2 CPU cores in minutes."),
        file=sys.stderr, flush=True,
    )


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
  if args.print_config:
    print(json.dumps(cfg.to_dict(), indent=1))
    return 0
  workdir = (args.workdir or pathlib.Path("runs") / cfg.name).absolute()
  n_dev = len(jax.local_devices())
  if cfg.ppo.max_devices:
    n_dev = min(n_dev, cfg.ppo.max_devices)
  config_lib.validate(cfg, n_dev)

  ckpt_dir = workdir / "checkpoints"
  has_ckpt = ckpt_dir.is_dir() and any(ckpt_dir.iterdir())
  if has_ckpt and not args.resume:
    raise config_lib.ConfigError(
        f"{workdir} already holds checkpoints: add --resume to continue, or"
        " pick a new --workdir"
    )
  if args.resume and not has_ckpt:
    raise checkpoint.CheckpointError(
        f"--resume: no checkpoint in {ckpt_dir}; drop --resume to start"
    )
  workdir.mkdir(parents=True, exist_ok=True)
  mngr = checkpoint.manager(ckpt_dir, cfg.train.keep_checkpoints)

  meta, resume_step = None, None
  if args.resume:
    resume_step = mngr.latest_step()
    if resume_step is None:
      raise checkpoint.CheckpointError(
          f"--resume: {ckpt_dir} holds no finished checkpoint (only partial"
          " ones); start a new --workdir"
      )
    meta = checkpoint.read_meta(mngr, resume_step)
    changed = [
        (k, a, b) for k, a, b in _diff(meta["config"], cfg.to_dict())
        if not k.startswith(RESUMABLE_CHANGES)
    ]
    if changed:
      k, a, b = changed[0]
      raise checkpoint.CheckpointError(
          f"--resume: config differs from the checkpoint's at {k} ({a!r} in"
          f" the checkpoint, {b!r} now); resume with the same preset and"
          " overrides"
      )
    if meta["device_count"] != n_dev:
      raise checkpoint.CheckpointError(
          f"--resume: checkpoint was written on {meta['device_count']}"
          f" devices, this machine has {n_dev}; resume with the same count"
          " (ppo.max_devices)"
      )

  # Heavy imports and model compilation only after the cheap checks.
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  env = env_lib.StairEnv(cfg.env)
  trainer = ppo.Trainer(env, cfg.ppo)
  on_cpu = trainer.devices[0].platform == "cpu"
  _banner(cfg, trainer, on_cpu)

  obs_size = {k: list(v) for k, v in env.observation_size.items()}
  base_meta = {
      "config": cfg.to_dict(),
      "observation_size": obs_size,
      "action_size": env.action_size,
      "device_count": n_dev,
      "task": cfg.env.task,
  }
  if meta is not None:
    if meta["observation_size"] != obs_size or (
        meta["action_size"] != env.action_size
    ):
      raise checkpoint.CheckpointError(
          f"--resume: checkpoint has observation sizes"
          f" {meta['observation_size']} / action size {meta['action_size']},"
          f" the env now has {obs_size} / {env.action_size}"
      )

  t0 = time.monotonic()
  run_state = trainer.init(cfg.ppo.seed)
  if resume_step is not None:
    template = {
        "train": ppo.unreplicate(run_state.train),
        "env": run_state.env,
        "key": run_state.key,
    }
    saved = checkpoint.restore_state(mngr, resume_step, template)
    run_state = ppo.strong(ppo.Run(
        train=trainer.replicate(saved["train"]),
        env=trainer.shard(list(_split(saved["env"], n_dev))),
        key=trainer.shard(list(saved["key"])),
    ))
    print(f"resumed {workdir} at {resume_step:,} env steps", flush=True)

  per_iter = trainer.steps_per_iteration
  steps = int(np.asarray(run_state.train.iteration)[0]) * per_iter
  total = cfg.ppo.num_timesteps
  logger = Logger(workdir, cfg.train.tensorboard)
  (workdir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=1))

  def save(step):
    state = {
        "train": ppo.unreplicate(run_state.train),
        "env": run_state.env,
        "key": run_state.key,
    }
    policy = ppo.policy_params(ppo.unreplicate(run_state.train))
    checkpoint.save(mngr, step, state, policy, base_meta)

  stop = Stop()
  old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
  bar = tqdm.tqdm(total=total, initial=steps, unit="step", unit_scale=True,
                  disable=args.no_progress, dynamic_ncols=True)
  last_ckpt = steps
  recent_success = []
  compile_s = None
  t_train = 0.0
  try:
    while steps < total and not stop.requested:
      t = time.monotonic()
      train, env_state, key, (sums, losses) = trainer.iteration(
          run_state.train, run_state.env, run_state.key
      )
      run_state = ppo.Run(train, env_state, key)
      metrics = trainer.summarize(sums, losses)
      dt = time.monotonic() - t
      steps += per_iter
      if compile_s is None:
        compile_s = time.monotonic() - t0
        if on_cpu and total > 2_000_000:
          print(f"measured: first iteration (with compilation) took"
                f" {compile_s:.0f} s", file=sys.stderr, flush=True)
      else:
        t_train += dt
      sps = per_iter / dt
      metrics.update({
          "time/sps": sps,
          "time/wall": time.monotonic() - t0,
          "time/compile": compile_s,
          "iteration": steps // per_iter,
      })
      if math.isfinite(metrics.get("episode/success", math.nan)):
        recent_success = (recent_success + [metrics["episode/success"]])[-10:]
      if (steps // per_iter) % cfg.train.log_every_iterations == 0:
        logger.write(steps, metrics)
      bar.update(per_iter)
      bar.set_postfix(
          sps=f"{sps:,.0f}",
          success=f"{metrics.get('episode/success', math.nan):.2f}",
          level=f"{metrics.get('curriculum/level', 0.0):.1f}",
          refresh=False,
      )
      if steps - last_ckpt >= cfg.train.checkpoint_every_steps:
        save(steps)
        last_ckpt = steps
    if steps != last_ckpt:
      save(steps)
  finally:
    bar.close()
    logger.close()
    for s, h in old.items():
      signal.signal(s, h)

  final = float(np.mean(recent_success)) if recent_success else math.nan
  summary = {
      "preset": cfg.name,
      "env_steps": steps,
      "checkpoint": str(ckpt_dir / str(steps)),
      "final_training_success": final,
      "compile_s": compile_s,
      "train_s": t_train,
      "stopped_early": stop.requested and steps < total,
  }
  (workdir / "summary.json").write_text(json.dumps(summary, indent=1))
  print(f"\ndone: {steps:,} env steps in {time.monotonic() - t0:.0f} s"
        f" (compile {compile_s or 0:.0f} s); checkpoint {summary['checkpoint']}")
  print(f"training success rate (last iterations): {final:.3f}")
  print(f"evaluate: python -m quadchair.evaluate {workdir} --task"
        f" {cfg.env.task} --episodes 100")
  return 0


def _split(tree, n):
  """Yields n per-device slices of a [devices, ...] tree."""
  for i in range(n):
    yield jax.tree_util.tree_map(lambda x, i=i: x[i], tree)


if __name__ == "__main__":
  sys.exit(run())
