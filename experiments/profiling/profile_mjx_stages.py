"""Where one mjx.step goes: MJX's own stages, each jitted on its own.

  python experiments/profiling/profile_mjx_stages.py 64

On the states of experiments/profiling/profile_step.py (ascent, 64 envs walked
1 s of zero action), full model and training variant in turns (ms per call of
one stage for the whole batch; raw `mjx.step`, without the variant's
broadphase). Separately jitted stages do not fuse, so they need not add up to
the step.
"""

import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import jax  # pylint: disable=wrong-import-position
from mujoco import mjx  # pylint: disable=wrong-import-position
from mujoco.mjx._src import collision_driver  # pylint: disable=wrong-import-position,protected-access
from mujoco.mjx._src import constraint  # pylint: disable=wrong-import-position,protected-access
from mujoco.mjx._src import forward  # pylint: disable=wrong-import-position,protected-access
from mujoco.mjx._src import smooth  # pylint: disable=wrong-import-position,protected-access
from mujoco.mjx._src import solver  # pylint: disable=wrong-import-position,protected-access

import profile_step  # pylint: disable=wrong-import-position


def stages(m):
  """{stage: fn(data)} of MJX's step for model `m`."""

  def position(d):
    for fn in (smooth.kinematics, smooth.com_pos, smooth.crb,
               smooth.factor_m):
      d = fn(m, d)
    return d

  return {
      "step": lambda d: mjx.step(m, d),
      "kin+com+crb+factor_m": position,
      "collision": lambda d: collision_driver.collision(m, d),
      "make_constraint": lambda d: constraint.make_constraint(m, d),
      "fwd_velocity": lambda d: forward.fwd_velocity(m, d),
      "fwd_actuation+acc": lambda d: forward.fwd_acceleration(
          m, forward.fwd_actuation(m, d)),
      "solver.solve": lambda d: solver.solve(m, d),
      "euler": lambda d: forward.euler(m, d),
  }


def main():
  batch = int(sys.argv[1]) if len(sys.argv) > 1 else 64
  built = []
  for pm in ("full", "training"):
    e, s, _, _ = profile_step.build(pm, batch, 50)
    built.append((e.physics.model, profile_step._mjx_data(s.pipeline_state)))  # pylint: disable=protected-access
  tables = [stages(m) for m, _ in built]
  for name in tables[0]:
    fns = [jax.jit(jax.vmap(t[name])) for t in tables]
    ins = [(d,) for _, d in built]
    for f, i in zip(fns, ins):
      jax.block_until_ready(f(*i))
    ms = profile_step.time_turns(fns, ins, 2.0, 0.25)
    print(json.dumps({"stage": name, "full_ms": round(ms[0], 2),
                      "training_ms": round(ms[1], 2)}), flush=True)


if __name__ == "__main__":
  main()
