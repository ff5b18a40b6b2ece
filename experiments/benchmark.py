"""Throughput of MJX physics and of the full stair env, at several batch sizes.

  python experiments/benchmark.py --out bench.json [--envs 1024 4096 8192]

physics: mjx.step of the PD-held robot (home posture, 57 kg passenger) on the
  default stair scene, vmapped; physics steps/s.
env: StairEnv.step with every sensor on (control steps/s, i.e. policy
  decisions), with and without LiDAR; plus the peak device memory.
  `--backend mjx mujoco` times both physics backends side by side (the C
  MuJoCo one at each of `--threads`), e.g. on a CPU:

  python experiments/benchmark.py --only env --backend mjx mujoco \
      --envs 64 256 --threads 1 2 --out cpu.json
Each number is timed after compilation over `--seconds` of stepping. The
record names the device; copy it into experiments/benchmarks.md.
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
from quadchair import env as env_lib  # pylint: disable=wrong-import-position
from quadchair import scene  # pylint: disable=wrong-import-position


def _peak_bytes():
  stats = jax.local_devices()[0].memory_stats() or {}
  return stats.get("peak_bytes_in_use")


def _time(fn, state, seconds):
  t = time.monotonic()
  state = fn(state)
  jax.block_until_ready(state)
  compile_s = time.monotonic() - t
  n, t = 0, time.monotonic()
  while time.monotonic() - t < seconds:
    state = fn(state)
    n += 1
  jax.block_until_ready(state)
  return n, time.monotonic() - t, compile_s


def physics(batch: int, seconds: float, unroll: int = 10):
  model, _ = scene.load("stairs", "ascent")
  data = mujoco.MjData(model)
  mujoco.mj_resetDataKeyframe(model, data, 0)
  mujoco.mj_forward(model, data)
  mx = mjx.put_model(model)
  dx = mjx.put_data(model, data)
  dx = jax.tree_util.tree_map(lambda x: jp.broadcast_to(x, (batch,) + x.shape),
                              dx)

  @jax.jit
  def run(d):
    def body(d, _):
      return jax.vmap(mjx.step, in_axes=(None, 0))(mx, d), None
    return jax.lax.scan(body, d, None, length=unroll)[0]

  n, dt, compile_s = _time(run, dx, seconds)
  return {"kind": "physics", "envs": batch,
          "steps_per_s": n * unroll * batch / dt, "compile_s": compile_s,
          "peak_bytes": _peak_bytes()}


def env_steps(batch: int, seconds: float, lidar: bool, unroll: int = 10,
              ctrl_dt: float = 0.02, backend: str = "mjx", threads: int = 0):
  c = env_lib.default_config("ascent")
  c.lidar.enabled = lidar
  c.ctrl_dt = ctrl_dt
  c.backend = backend
  c.mujoco_threads = threads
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

  n, dt, compile_s = _time(run, state, seconds)
  return {"kind": "env", "envs": batch, "lidar": lidar, "backend": backend,
          "threads": e.physics.nthread if backend == "mujoco" else None,
          "rays": int(2 * c.lidar.num_azimuth * len(c.lidar.layers_deg))
          if lidar else 0, "ctrl_dt": ctrl_dt,
          "steps_per_s": n * unroll * batch / dt, "compile_s": compile_s,
          "peak_bytes": _peak_bytes()}


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--out", type=pathlib.Path, required=True)
  p.add_argument("--envs", type=int, nargs="+", default=[1024, 4096, 8192])
  p.add_argument("--seconds", type=float, default=10.0)
  p.add_argument("--only", choices=("physics", "env"), default=None)
  p.add_argument("--backend", nargs="+", default=["mjx"],
                 choices=("mjx", "mujoco"), help="env physics backends")
  p.add_argument("--threads", type=int, nargs="+", default=[0],
                 help="C MuJoCo threads (0 = all cores)")
  args = p.parse_args()
  device = jax.local_devices()[0]
  records = []

  def record(r):
    r["device"] = f"{device.platform}:{device.device_kind}"
    records.append(r)
    print(json.dumps(r), flush=True)
    args.out.write_text(json.dumps(records, indent=1))

  if args.only in (None, "physics"):
    for b in args.envs:
      record(physics(b, args.seconds))
  if args.only in (None, "env"):
    for backend in args.backend:
      for threads in (args.threads if backend == "mujoco" else [0]):
        for b in args.envs:
          record(env_steps(b, args.seconds, lidar=True, backend=backend,
                           threads=threads))
    if "mjx" in args.backend:
      record(env_steps(max(args.envs), args.seconds, lidar=False))


if __name__ == "__main__":
  main()
