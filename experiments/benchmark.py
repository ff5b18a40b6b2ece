"""Throughput of MJX physics and of the full stair env, at several batch sizes.

  python experiments/benchmark.py --out bench.json [--envs 1024 4096 8192]

physics: mjx.step of the PD-held robot (home posture, 57 kg passenger) on the
  default stair scene, vmapped; physics steps/s (the training variant with
  the env's broadphase, quadchair.broadphase).
env: StairEnv.step with every sensor on (control steps/s, i.e. policy
  decisions), with and without LiDAR; plus the peak device memory.
train: one PPO training iteration (`ppo.Trainer.iteration`: unrolls, GAE,
  SGD) of the ascent preset on MJX with `--envs` envs (batch = envs, 4
  minibatches); env steps/s and the compile time of the training step.
  `--backend mjx mujoco` times both physics backends side by side (the C
  MuJoCo one at each of `--threads`), e.g. on a CPU:

  python experiments/benchmark.py --only env --backend mjx mujoco \
      --envs 64 256 --threads 1 2 --out cpu.json

`--stairs-mix` times the env with the ascent_stairs preset's staircase mix
(quadchair/stair_mix.py: boxes slid per episode), or with the staircases
named after it (turning ones laid into the box slots, stair_shapes), side
by side with the env's one staircase, e.g. on a CPU:

  python experiments/benchmark.py --only env --backend mjx mujoco \
      --envs 64 --stairs-mix --out mix.json
  python experiments/benchmark.py --only env --backend mjx mujoco \
      --envs 64 --stairs-mix straight l_shaped spiral --out turning.json

`--physics-model full training` times the full model and the training
variant (env.physics_model, quadchair.variant) of each measurement side by
side: both are compiled, then stepped in turns of `--turn` seconds until each
ran `--seconds`, so a change in the machine's load slows both alike.
Each number is timed after compilation; the compile time is that of the
first call. Peak memory is the process's peak so far (with two models, the
larger one's). The record names the device; copy it into
experiments/benchmarks.md.
"""

import argparse
import json
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

import jax  # pylint: disable=wrong-import-position
import jax.numpy as jp  # pylint: disable=wrong-import-position
import mujoco  # pylint: disable=wrong-import-position
from mujoco import mjx  # pylint: disable=wrong-import-position

import quadchair  # pylint: disable=wrong-import-position,unused-import
from quadchair import broadphase  # pylint: disable=wrong-import-position
from quadchair import chair  # pylint: disable=wrong-import-position
from quadchair import config  # pylint: disable=wrong-import-position
from quadchair import env as env_lib  # pylint: disable=wrong-import-position
from quadchair import ppo  # pylint: disable=wrong-import-position
from quadchair import scene  # pylint: disable=wrong-import-position
from quadchair import variant  # pylint: disable=wrong-import-position


def _peak_bytes():
  stats = jax.local_devices()[0].memory_stats() or {}
  return stats.get("peak_bytes_in_use")


def _compile(fn, state):
  """Runs `fn` once; returns the new state and the seconds it took."""
  t = time.monotonic()
  state = fn(state)
  jax.block_until_ready(state)
  return state, time.monotonic() - t


def _race(fns, states, seconds: float, turn: float):
  """Steps each fn on its state in turns of `turn` s until each ran
  `seconds`; returns (calls, seconds) per fn."""
  calls, spent = [0] * len(fns), [0.0] * len(fns)
  states = list(states)
  while min(spent) < seconds:
    for i, fn in enumerate(fns):
      t = time.monotonic()
      while time.monotonic() - t < turn:
        states[i] = fn(states[i])
        calls[i] += 1
      jax.block_until_ready(states[i])
      spent[i] += time.monotonic() - t
  return list(zip(calls, spent))


def _side_by_side(builds, seconds: float, turn: float):
  """[(fn, state, record, steps per call)] -> the records with steps/s and
  compile time filled in."""
  states, fns = [], []
  for fn, state, rec, _ in builds:
    state, rec["compile_s"] = _compile(fn, state)
    states.append(state)
    fns.append(fn)
  out = []
  for (_, _, rec, per_call), (n, dt) in zip(
      builds, _race(fns, states, seconds, turn)):
    out.append({**rec, "steps_per_s": n * per_call / dt,
                "timed_s": dt, "peak_bytes": _peak_bytes()})
  return out


def physics(batch: int, unroll: int = 10, physics_model: str = "full"):
  """(fn, state, record, steps per call) of vmapped mjx.step."""
  if physics_model == "full":
    model, _ = scene.load("stairs", "ascent")
  else:
    model, _ = variant.load("stairs", "ascent", chair.default_config(),
                            sensors="none")
  data = mujoco.MjData(model)
  mujoco.mj_resetDataKeyframe(model, data, 0)
  mujoco.mj_forward(model, data)
  mx = mjx.put_model(model)
  dx = mjx.put_data(model, data)
  dx = jax.tree_util.tree_map(lambda x: jp.broadcast_to(x, (batch,) + x.shape),
                              dx)

  # The variant steps as the env's MJX backend steps it (quadchair.broadphase).
  culls = broadphase.plan(model) if physics_model == "training" else {}
  step = (lambda m, d: broadphase.step(m, d, culls)) if culls else mjx.step

  @jax.jit
  def run(d):
    def body(d, _):
      return jax.vmap(step, in_axes=(None, 0))(mx, d), None
    return jax.lax.scan(body, d, None, length=unroll)[0]

  rec = {"kind": "physics", "envs": batch, "physics_model": physics_model,
         "nv": model.nv, "npair": model.npair, "broadphase": bool(culls)}
  return run, dx, rec, unroll * batch


def env_steps(batch: int, lidar: bool, unroll: int = 10,
              ctrl_dt: float = 0.02, backend: str = "mjx", threads: int = 0,
              physics_model: str = "full", mix: tuple = ()):
  """(fn, state, record, steps per call) of vmapped StairEnv.step; `mix`:
  staircases drawn per episode (env.mix.stairs)."""
  c = env_lib.default_config("ascent")
  c.mix.stairs = tuple(mix)
  c.lidar.enabled = lidar
  c.ctrl_dt = ctrl_dt
  c.backend = backend
  c.mujoco_threads = threads
  c.physics_model = physics_model
  e = env_lib.StairEnv(c)
  state = jax.jit(jax.vmap(e.reset))(
      jax.random.split(jax.random.PRNGKey(0), batch)
  )
  action = jp.zeros((batch, e.action_size))

  @jax.jit
  def run(s):
    def body(s, _):
      return jax.vmap(e.step)(s, action), None
    return jax.lax.scan(body, s, None, length=unroll)[0]

  rec = {"kind": "env", "envs": batch, "lidar": lidar, "backend": backend,
         "physics_model": physics_model, "stairs_mix": list(mix),
         "threads": e.physics.nthread if backend == "mujoco" else None,
         "rays": int(2 * c.lidar.num_azimuth * len(c.lidar.layers_deg))
         if lidar else 0, "ctrl_dt": ctrl_dt}
  return run, state, rec, unroll * batch


def train_steps(batch: int, physics_model: str = "full",
                preset: str = "ascent"):
  """(fn, run, record, env steps per call) of one PPO iteration on MJX."""
  c = config.load_preset(preset)
  c.env.backend = "mjx"
  c.env.physics_model = physics_model
  c.ppo.num_envs = c.ppo.batch_size = batch
  c.ppo.num_minibatches = 4
  trainer = ppo.Trainer(env_lib.StairEnv(c.env), c.ppo,
                        devices=jax.local_devices()[:1])

  def run(r: ppo.Run):
    train, env_state, key, _ = trainer.iteration(r.train, r.env, r.key)
    return ppo.Run(train, env_state, key)

  rec = {"kind": "train", "envs": batch, "physics_model": physics_model,
         "preset": preset, "unroll_length": c.ppo.unroll_length,
         "hidden": list(c.ppo.policy_hidden_layer_sizes)}
  return run, trainer.init(0), rec, trainer.steps_per_iteration


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--out", type=pathlib.Path, required=True)
  p.add_argument("--envs", type=int, nargs="+", default=[1024, 4096, 8192])
  p.add_argument("--seconds", type=float, default=10.0)
  p.add_argument("--turn", type=float, default=1.0,
                 help="s per turn when timing several physics models")
  p.add_argument("--only", nargs="+", choices=("physics", "env", "train"),
                 default=["physics", "env"])
  p.add_argument("--backend", nargs="+", default=["mjx"],
                 choices=("mjx", "mujoco"), help="env physics backends")
  p.add_argument("--threads", type=int, nargs="+", default=[0],
                 help="C MuJoCo threads (0 = all cores)")
  p.add_argument("--lidar-off", action=argparse.BooleanOptionalAction,
                 default=True,
                 help="also time the MJX env step without LiDAR (max envs)")
  p.add_argument("--physics-model", nargs="+", default=["full"],
                 choices=variant.MODELS, help="env.physics_model values")
  p.add_argument("--stairs-mix", nargs="*", default=None, metavar="NAME",
                 help="time the env with and without a staircase mix, side"
                 " by side: these staircases, or with no names the"
                 " ascent_stairs preset's")
  args = p.parse_args()
  mixes = [()]
  if args.stairs_mix is not None:
    mixes.append(tuple(args.stairs_mix) or tuple(
        config.load_preset("ascent_stairs").env.mix.stairs))
  device = jax.local_devices()[0]
  records = []

  def record(builds):
    for r in _side_by_side(builds, args.seconds, args.turn):
      r["device"] = f"{device.platform}:{device.device_kind}"
      records.append(r)
      print(json.dumps(r), flush=True)
    args.out.write_text(json.dumps(records, indent=1))

  models = args.physics_model
  if "physics" in args.only:
    for b in args.envs:
      record([physics(b, physics_model=pm) for pm in models])
  if "env" in args.only:
    for backend in args.backend:
      for threads in (args.threads if backend == "mujoco" else [0]):
        for b in args.envs:
          record([env_steps(b, lidar=True, backend=backend, threads=threads,
                            physics_model=pm, mix=mix)
                  for pm in models for mix in mixes])
    if "mjx" in args.backend and args.lidar_off:
      record([env_steps(max(args.envs), lidar=False, physics_model=pm)
              for pm in models])
  if "train" in args.only:
    for b in args.envs:
      record([train_steps(b, physics_model=pm) for pm in models])


if __name__ == "__main__":
  main()
