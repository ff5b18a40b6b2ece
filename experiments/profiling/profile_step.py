"""Where one MJX env decision goes: its pieces, each jitted on its own.

  python experiments/profiling/profile_step.py --envs 64 --seconds 4 \
      --out prof.json

Builds `StairEnv` (ascent, MJX) for each `--physics-model`, walks the
vmapped batch for `--warmup` decisions of zero action, then times each piece
of `StairEnv.step` on that state, vmapped over the batch and jitted alone,
the models in turns of `--turn` seconds (as experiments/benchmark.py does),
so a change in the machine's load slows both alike. Pieces run as often as
one decision runs them (x4: once per TG update). Separately jitted pieces
do not fuse, so their sum need not equal the whole step.
"""

import argparse
import json
import pathlib
import sys
import time
from typing import NamedTuple

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))

import jax  # pylint: disable=wrong-import-position
import jax.numpy as jp  # pylint: disable=wrong-import-position
from mujoco import mjx  # pylint: disable=wrong-import-position

from quadchair import chair  # pylint: disable=wrong-import-position
from quadchair import curriculum  # pylint: disable=wrong-import-position
from quadchair import env as env_lib  # pylint: disable=wrong-import-position
from quadchair import sensors  # pylint: disable=wrong-import-position


class _Poses(NamedTuple):
  """The poses `StairEnv.quick_fall` reads."""

  xmat: jax.Array
  geom_xpos: jax.Array
  geom_xmat: jax.Array


def _mjx_data(data):
  """The mjx.Data inside a backend's data (`physics.Mapped` or itself)."""
  return getattr(data, "data", data)


def pieces(e: env_lib.StairEnv):
  """{name: fn(state, action, ctrl)} for one env; see the module docstring."""
  n_tg, trunk = e._n_tg, e.ids.trunk  # pylint: disable=protected-access
  no_lidar = e.config.lidar.copy_and_resolve_references()
  no_lidar.enabled = False
  ph = e.physics

  def repeat(fn):
    """fn(data) -> data, run n_tg times as one decision does."""
    return lambda d: jax.lax.scan(lambda d, _: (fn(d), None), d, None,
                                  length=n_tg)[0]

  def step(s, a, ctrl):
    del ctrl
    return e.step(s, a)

  def physics(s, a, ctrl):
    del a
    mass = s.info["mass"]
    return repeat(lambda d: ph.step(d, ctrl, mass, e._n_substeps))(  # pylint: disable=protected-access
        s.pipeline_state)

  def collision(s, a, ctrl):
    del a, ctrl
    m = ph.model_for(s.info["mass"])
    def once(d):  # the next call depends on this one's result
      dist = mjx.collision(m, d)._impl.contact.dist  # pylint: disable=protected-access
      return d.replace(geom_xpos=d.geom_xpos + 0.0 * dist.sum())
    return repeat(once)(_mjx_data(s.pipeline_state))

  def control(s, a, ctrl):
    del ctrl
    d = s.pipeline_state
    def once(info, _):
      ctrl, upd = e.control(info, d.xpos[trunk], d.xmat[trunk], a,
                            chair.feedback(d, e.chair_plant))
      return {**info, **upd}, ctrl
    return jax.lax.scan(once, s.info, None, length=n_tg)

  def quick_fall(s, a, ctrl):
    del a, ctrl
    d = s.pipeline_state
    def once(x, _):  # the next call depends on this one's result
      fell, xpos = x
      poses = _Poses(d.xmat, xpos, d.geom_xmat)
      fell = fell | e.quick_fall(s.info, poses)
      return (fell, xpos + 0.0 * fell), None
    return jax.lax.scan(once, (jp.zeros((), bool), d.geom_xpos), None,
                        length=n_tg)[0]

  def readings(s, a, ctrl):
    del a, ctrl
    return ph.readings(s.pipeline_state)

  def lidar(s, a, ctrl):
    del a, ctrl
    return ph.readings(s.pipeline_state).lidar

  def readings_no_lidar(s, a, ctrl):
    del a, ctrl
    d = s.pipeline_state
    if hasattr(d, "data"):
      d = d.data.replace(qpos=d.qpos, qvel=d.qvel)
    return sensors.from_mjx(ph.model, d, e.ids, no_lidar)

  def finish(s, a, ctrl):
    del ctrl
    r = ph.readings(s.pipeline_state)
    return e.finish_step(s.info, jax.lax.stop_gradient(r), a,
                         s.pipeline_state, jp.zeros((), bool))

  def touching(s, a, ctrl):
    del a, ctrl
    d = s.pipeline_state
    return e.touching(e.arena.flight_of(s.info), d.geom_xpos, d.geom_xmat)

  def navigation(s, a, ctrl):
    del a, ctrl
    xy = s.pipeline_state.xpos[trunk, :2]
    return (e.arena.nav_direction(s.info, xy),
            e.arena.goal_distance(s.info, xy))

  def reset(s, a, ctrl):
    del a, ctrl
    i = s.info
    cur = curriculum.State(i["level"], i["history"], i["count"])
    return e._reset_episode(i["rng"], cur, active=s.done > 0)  # pylint: disable=protected-access

  return {
      "env step (whole decision)": step,
      "physics: mjx.step x4": physics,
      "  of it: mjx.collision x4": collision,
      "TG + IK + chair rule (control) x4": control,
      "quick_fall (tilt + touch checks) x4": quick_fall,
      "readings (LiDAR + toe forces + state)": readings,
      "  LiDAR alone (96 rays)": lidar,
      "  readings without LiDAR": readings_no_lidar,
      "finish_step (readings + observation, outcome, reward)": finish,
      "  touch check x1": touching,
      "  navigation lookup x1 (direction + distance)": navigation,
      "reset of every env (selected where done)": reset,
  }


def build(physics_model: str, batch: int, warmup: int):
  """(env, walked batch state, zero action, ctrl of its first TG update)."""
  c = env_lib.default_config("ascent")
  c.backend = "mjx"
  c.physics_model = physics_model
  e = env_lib.StairEnv(c)
  state = jax.jit(jax.vmap(e.reset))(
      jax.random.split(jax.random.PRNGKey(0), batch))
  action = jp.zeros((batch, e.action_size))
  walk = jax.jit(lambda s: jax.lax.scan(
      lambda s, _: (jax.vmap(e.step)(s, action), None), s, None,
      length=warmup)[0])
  state = walk(state)
  trunk = e.ids.trunk
  ctrl = jax.vmap(lambda s: e.control(
      s.info, s.pipeline_state.xpos[trunk], s.pipeline_state.xmat[trunk],
      jp.zeros(e.action_size),
      chair.feedback(s.pipeline_state, e.chair_plant))[0])(state)
  return e, state, action, ctrl


def time_turns(fns, args, seconds: float, turn: float):
  """Calls each fn(*args[i]) in turns of `turn` s until each ran `seconds`;
  ms per call of each."""
  calls, spent = [0] * len(fns), [0.0] * len(fns)
  while min(spent) < seconds:
    for i, fn in enumerate(fns):
      t = time.monotonic()
      while time.monotonic() - t < turn:
        jax.block_until_ready(fn(*args[i]))
        calls[i] += 1
      spent[i] += time.monotonic() - t
  return [1e3 * s / n for n, s in zip(calls, spent)]


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--out", type=pathlib.Path, required=True)
  p.add_argument("--envs", type=int, default=64)
  p.add_argument("--seconds", type=float, default=4.0)
  p.add_argument("--turn", type=float, default=0.5)
  p.add_argument("--warmup", type=int, default=50,
                 help="decisions walked before timing (50 = 1 s)")
  p.add_argument("--physics-model", nargs="+", default=["full", "training"])
  p.add_argument("--only", nargs="*", default=None,
                 help="piece names (substrings) to time; default all")
  args = p.parse_args()
  built = [build(pm, args.envs, args.warmup) for pm in args.physics_model]
  tables = [pieces(e) for e, *_ in built]
  records = []
  for name in tables[0]:
    if args.only and not any(o in name for o in args.only):
      continue
    fns, ins, compile_s = [], [], []
    for (_, state, action, ctrl), table in zip(built, tables):
      fn = jax.jit(jax.vmap(table[name]))
      t = time.monotonic()
      jax.block_until_ready(fn(state, action, ctrl))
      compile_s.append(time.monotonic() - t)
      fns.append(fn)
      ins.append((state, action, ctrl))
    ms = time_turns(fns, ins, args.seconds, args.turn)
    rec = {"piece": name, "envs": args.envs, "ms": dict(
        zip(args.physics_model, ms)), "compile_s": dict(
            zip(args.physics_model, compile_s))}
    records.append(rec)
    print(json.dumps(rec), flush=True)
    args.out.write_text(json.dumps(records, indent=1))


if __name__ == "__main__":
  main()
