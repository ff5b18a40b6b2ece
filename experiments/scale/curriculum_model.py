"""How many env steps does each curriculum rule cost before the full stair?

  python experiments/scale/curriculum_model.py [--envs 256 1024 4096 8192]
      [--speed 1.2] [--fail-s 40] [--learn-steps 7.5e6] [--json OUT]

No physics: the ascent preset's curriculum functions (curriculum.init,
advance, counts, record, the same calls the env and the trainer make) run
over simulated envs whose episodes last `distance / speed` seconds when
they succeed and `fail_s` when they fail, with one of two policies:

capable    succeeds at every level from the start: what the rule alone
           costs (its latency);
learning   can do level l only once the whole population has trained
           `learn_steps * l / (levels - 1)` env steps (0.97 success after
           that, 0.05 before): learning that does not depend on the env
           count, as the trainer's fixed samples per update intend.

For each rule (the presets' frontier rule; the per-env ladder the presets
used before, 2-episode window, up after a success) and env count, the env
steps until 90 % of the envs play the top level. Numbers go to
experiments/scale/README.md.
"""

import argparse
import json
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
# pylint: disable=wrong-import-position

import jax
import jax.numpy as jp
import numpy as np

from quadchair import config
from quadchair import curriculum

TOP_SHARE = 0.9


def episode_steps(cc, ctrl_dt, speed, fail_s):
  """[levels] decisions of a successful episode, and of a failed one."""
  dist = np.array([float(curriculum.params(cc, lv).distance)
                   for lv in range(curriculum.num_levels(cc))])
  ok = np.maximum(1, np.ceil(dist / speed / ctrl_dt)).astype(np.int32)
  return ok, max(1, math.ceil(fail_s / ctrl_dt))


def steps_to_top(cc, n_envs, ok_steps, fail_steps, able_from, decisions,
                 seed=0):
  """Env steps until TOP_SHARE of `n_envs` envs play the top level (inf if
  never in `decisions` decisions per env). `able_from[l]`: the env steps
  after which the policy can do level l."""
  top_level = curriculum.num_levels(cc) - 1
  ok_steps, able_from = jp.asarray(ok_steps), jp.asarray(able_from)

  def outcome(key, level, t):
    able = t >= able_from[level]
    p = jp.where(able, 0.97, 0.05)
    ok = jax.random.uniform(key, level.shape) < p
    return ok, jp.where(ok, ok_steps[level], fail_steps)

  def step(carry, xs):
    cur, table, left, ok = carry
    i, key = xs
    k_out, k_draw = jax.random.split(key)
    left = left - 1
    done = left <= 0
    new = curriculum.counts(cc, cur.level, done, ok)
    keys = jax.random.split(k_draw, n_envs)
    cur = jax.vmap(lambda s, d, o, k: curriculum.advance(
        cc, s, table, d, o, k))(cur, done, ok, keys)
    table = curriculum.record(cc, table, new)
    new_ok, new_len = outcome(k_out, cur.level, (i + 1) * n_envs)
    left = jp.where(done, new_len, left)
    ok = jp.where(done, new_ok, ok)
    return (cur, table, left, ok), jp.mean(cur.level == top_level)

  @jax.jit
  def run(key):
    k_init, k_first, k_steps = jax.random.split(key, 3)
    cur = jax.vmap(lambda k: curriculum.init(cc, k))(
        jax.random.split(k_init, n_envs))
    ok, left = outcome(k_first, cur.level, 0)
    xs = (jp.arange(decisions), jax.random.split(k_steps, decisions))
    _, top = jax.lax.scan(
        step, (cur, curriculum.empty_table(cc), left, ok), xs)
    return top

  top = np.asarray(run(jax.random.PRNGKey(seed)))
  hit = np.flatnonzero(top >= TOP_SHARE)
  return float((hit[0] + 1) * n_envs) if hit.size else math.inf


def rules(cc):
  """The presets' frontier rule and the ladder they used before."""
  ladder = cc.copy_and_resolve_references()
  ladder.mode, ladder.window, ladder.promote, ladder.demote = (
      "ladder", 2, 1, 0)
  return {"frontier": cc, "ladder": ladder}


def main():
  p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  p.add_argument("--envs", type=int, nargs="+",
                 default=[256, 1024, 4096, 8192])
  p.add_argument("--speed", type=float, default=1.2,
                 help="m/s of a successful episode (the shipped ascent:"
                 " 6.5 m in 5.3 s)")
  p.add_argument("--fail-s", type=float, default=40.0,
                 help="s a failed episode lasts (40 = the time limit)")
  p.add_argument("--learn-steps", type=float, default=7.5e6,
                 help="env steps the learning policy needs for the top")
  p.add_argument("--max-steps", type=float, default=60e6)
  p.add_argument("--json", type=pathlib.Path)
  args = p.parse_args()
  cfg = config.load_preset("ascent")
  cc = cfg.env.curriculum
  n = curriculum.num_levels(cc)
  ok_steps, fail_steps = episode_steps(cc, cfg.env.ctrl_dt, args.speed,
                                       args.fail_s)
  policies = {
      "capable": np.zeros(n),
      "learning": args.learn_steps * np.arange(n) / (n - 1),
  }
  rows = []
  print(f"| policy | rule | {' | '.join(f'{e} envs' for e in args.envs)} |")
  print(f"| --- | --- |{' --- |' * len(args.envs)}")
  for pol, able in policies.items():
    for name, rule in rules(cc).items():
      cells = []
      for n_envs in args.envs:
        decisions = int(args.max_steps // n_envs)
        steps = steps_to_top(rule, n_envs, ok_steps, fail_steps, able,
                             decisions)
        rows.append({"policy": pol, "rule": name, "envs": n_envs,
                     "env_steps_to_top": steps})
        cells.append("never" if math.isinf(steps) else f"{steps / 1e6:.1f}M")
      print(f"| {pol} | {name} | {' | '.join(cells)} |", flush=True)
  if args.json:
    args.json.write_text(json.dumps({"args": vars(args) | {
        "json": str(args.json)}, "rows": rows}, indent=1))


if __name__ == "__main__":
  main()
