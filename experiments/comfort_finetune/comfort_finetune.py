"""What fine-tuning for comfort does to a training run (issue 18).

  python experiments/comfort_finetune/comfort_finetune.py runs/ftA_ascent \
      runs/ftB_ascent --since 10649600 [--every 500000] [--start-scale -0.1]

For each training workdir (a run resumed from a shipped policy's final
checkpoint with other reward scales), a markdown table from its metrics.jsonl:
env steps, training success, mean curriculum level, mean episode length, the
largest seat pitch of the episodes, and the seat's Wk-weighted vertical
acceleration as the env's comfort term sees it, a_w = sqrt(-reward/comfort /
|scale| / ctrl_dt) (m/s^2; the term is scale x a_w^2 per second, logged per
decision; experiments/comfort_reward/README.md shows it reads 0.86-0.92 of the
evaluator's offline a_w z). The scale is the one the run was trained with at
that point: --start-scale up to the resume (--since env steps), the run's
config.json after.
"""

import argparse
import json
import math
import pathlib
import sys


def rows(workdir: pathlib.Path, every: int, since: int):
  """Metrics rows about `every` env steps apart, from `since` on."""
  path = workdir / "metrics.jsonl"
  try:
    found = [json.loads(line) for line in path.read_text().splitlines()]
  except (OSError, ValueError) as e:
    raise SystemExit(f"{path}: no training metrics ({e})") from None
  out, next_at = [], since
  for r in found:
    if r["env_steps"] >= next_at:
      out.append(r)
      next_at = r["env_steps"] + every
  if found and (not out or found[-1] is not out[-1]):
    out.append(found[-1])
  return out


def scale_at(workdir: pathlib.Path) -> tuple[dict, float]:
  """(reward scales, ctrl_dt) of the run's config."""
  cfg = json.loads((workdir / "config.json").read_text())
  return cfg["env"]["reward"]["scales"], cfg["env"]["ctrl_dt"]


def table(workdir: pathlib.Path, every: int, since: int,
          start_scale: float) -> str:
  scales, dt = scale_at(workdir)
  scale = scales["comfort"]
  lines = [
      f"{workdir.name}: comfort scale {start_scale:g} up to the resume;"
      f" after it comfort {scale:g}, seat_level {scales['seat_level']:g},"
      f" goal {scales['goal']:g}",
      "",
      "| env steps | success | mean level | episode s | seat max deg |"
      " comfort term's a_w m/s^2 |",
      "| --- | --- | --- | --- | --- | --- |",
  ]
  for r in rows(workdir, every, since):
    s = abs(scale if r["env_steps"] > since else start_scale)
    aw = math.sqrt(max(-r["reward/comfort"], 0.0) / s / dt) if s else math.nan
    lines.append(
        f"| {r['env_steps']:,} | {r['episode/success']:.2f} |"
        f" {r['curriculum/level']:.2f} | {r['episode/length']:.2f} |"
        f" {r['episode/seat_max_deg']:.1f} | {aw:.2f} |")
  return "\n".join(lines)


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("workdirs", nargs="+", type=pathlib.Path)
  p.add_argument("--every", type=int, default=500_000)
  p.add_argument("--since", type=int, required=True,
                 help="env steps at the resume: rows up to it were trained"
                 " with --start-scale")
  p.add_argument("--start-scale", type=float, default=-0.1,
                 help="the comfort scale before the resume (the presets')")
  args = p.parse_args(argv)
  for w in args.workdirs:
    print(table(w, args.every, args.since, args.start_scale) + "\n")
  return 0


if __name__ == "__main__":
  sys.exit(main())
