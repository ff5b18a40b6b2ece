"""Why each evaluator episode ends: which part touched, or how it tilted.

  python experiments/steep_clearance/ends.py --stairs steep_20 --seeds 0-7
      [--config.env.KEY=VALUE ...]

Runs the evaluator's episodes as it does (quadchair.evaluate.Worker: the
shipped ascent policy's deterministic action in its card's env, seed i
being the evaluator's episode i at --seed 0) and prints per episode how it
ended: the time, the trunk's place, pitch, roll and tilt, the toes, the
seat slides' places, and the least clearance (signed distance less
radius, m) of the touch samples (chair, passenger, trunk) to the stair
boxes and the floor, over the episode and at its end, with the geom. The
evaluator's report counts the touches (`trunk_contacts`) among the falls,
but names neither the part nor a tilt past `env.termination.max_tilt_deg`.
"""

import argparse
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
# The imports below need the repository root on the path first.
# pylint: disable=wrong-import-position

import jax
import numpy as np

from quadchair import checkpoint
from quadchair import cpu_sim
from quadchair import evaluate
from quadchair import ppo
from quadchair import sensors
from quadchair import suspension
from quadchair import touch

CARD = "models/policies/ascent"


def _seeds(text: str) -> list[int]:
  """"0-7" or "0,3,5" to a list of seeds."""
  if "-" in text:
    lo, hi = text.split("-")
    return list(range(int(lo), int(hi) + 1))
  return [int(s) for s in text.split(",")]


def _name(model, g: int) -> str:
  return model.geom(g).name or f"{model.body(model.geom_bodyid[g]).name}#{g}"


def episode(sim: cpu_sim.CpuSim, act, seed: int) -> str:
  """One episode's ending, as a line; `act` maps an observation to the
  policy's action."""
  m, d = sim.model, sim.data
  arena, samples = sim.env.arena, sim.env.judge.body_samples
  slides = {a: m.joint(n).qposadr[0] for a, n in
            zip("xz", (suspension.HORIZONTAL[0], suspension.JOINT))}
  obs = sim.reset(jax.random.PRNGKey(seed))
  flight = arena.flight_of(sim.info)
  centers, boxes = np.asarray(arena.box_centers(flight)), arena.solid_at(flight)
  least, steps = (math.inf, "", 0.0), 0
  while True:
    obs, out, _ = sim.step(act(obs))
    steps += 1
    pts = np.asarray(touch.world_points(samples, d.geom_xpos,
                                        d.geom_xmat.reshape(-1, 3, 3)))
    dist = np.minimum(
        np.asarray(touch.box_distance(pts, centers, boxes)).min(axis=1),
        pts[:, 2]) - samples.radius
    k = int(np.argmin(dist))
    t = steps * sim.env.config.ctrl_dt
    if dist[k] < least[0]:
      least = (float(dist[k]), _name(m, samples.geom[k]), t)
    if bool(out["done"]):
      break
  rot = d.xmat[sim.ids.trunk].reshape(3, 3)
  pitch, roll = (math.degrees(float(v)) for v in sensors.pitch_roll(rot))
  tilt = math.degrees(math.acos(float(np.clip(rot[2, 2], -1.0, 1.0))))
  toes = np.asarray(sim.last_readings.toe_pos, float)
  return (
      f"seed {seed}: {t:.2f} s, success {bool(out['success'])}, touch"
      f" {bool(out['touched'])}; trunk x {d.qpos[0]:+.2f} z {d.qpos[2]:.2f} m,"
      f" pitch {pitch:.1f} roll {roll:.1f} tilt {tilt:.1f} deg; toes x"
      f" {np.round(toes[:, 0], 2).tolist()} z"
      f" {np.round(toes[:, 2], 2).tolist()};"
      f" seat slides x {d.qpos[slides['x']]:+.3f} z {d.qpos[slides['z']]:+.3f}"
      f" m; least clearance {least[0]:+.3f} m ({least[1]}, {least[2]:.2f} s),"
      f" at the end {dist[k]:+.3f} m ({_name(m, samples.geom[k])})")


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  p.add_argument("--stairs", default="steep_20")
  p.add_argument("--seeds", default="0-7", help='"0-7" or "0,3,5"')
  args, rest = p.parse_known_args(argv)
  extra = []
  for item in rest:
    if not item.startswith("--config.env.") or "=" not in item:
      p.error(f"unknown argument {item!r}: use --config.env.KEY=VALUE")
    extra.append(tuple(item[len("--config."):].split("=", 1)))
  networks, params, meta = checkpoint.load_policy(CARD)
  sim = cpu_sim.CpuSim(evaluate.env_config(meta, evaluate.Scenario(
      task="ascent", stairs=args.stairs, extra=tuple(extra))))
  policy = ppo.make_inference_fn(networks)(params, deterministic=True)
  act = jax.jit(lambda obs: policy(obs, jax.random.PRNGKey(0))[0])
  for seed in _seeds(args.seeds):
    print(episode(sim, act, seed), flush=True)
  return 0


if __name__ == "__main__":
  sys.exit(main())
