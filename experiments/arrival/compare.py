"""Policies under the paper's goal rule and under arrival, side by side.

  python experiments/arrival/compare.py --policy LABEL=TASK=PATH ... \
      [--episodes 40] [--workers 2] [--out experiments/arrival/compare.md]

For each policy (a workdir, checkpoint or export; an export runs with its
model card's env settings) the evaluator's full-difficulty episodes, seeds
0..N-1, under two success rules (quadchair.arrival):

  entry    the paper's: success on entering the goal region at any speed
           (env.arrival.hold_s=0, env.arrival.slow_radius=0: no fade);
  arrival  the env's default: standing in the goal region below
           stop_speed for hold_s, the gait fading out near the goal.

One table row per policy and rule, from `quadchair.evaluate`'s reports
(kept as JSON next to the table): success, reached, peak speed in the last
metre and on the flight, time to stop, seat comfort.
"""

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from quadchair import checkpoint  # pylint: disable=wrong-import-position
from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import evaluate  # pylint: disable=wrong-import-position

RULES = {
    "entry": (("arrival.hold_s", "0"), ("arrival.slow_radius", "0")),
    "arrival": (),
}


def _policy(text: str):
  label, task, path = text.split("=", 2)
  return label, task, path


def evaluate_rule(path, task, rule, episodes, workers) -> dict:
  extra = checkpoint.card_settings(path) + RULES[rule]
  scenario = evaluate.Scenario(task=task, extra=extra)
  rows, meta = evaluate.run_episodes(path, scenario, episodes, workers,
                                     seed=0, progress=False)
  return evaluate.summarize(rows, scenario, meta)


def _m(r: dict, key: str, stat: str = "mean", fmt: str = "{:.2f}") -> str:
  v = r.get(key)
  return fmt.format(v[stat]) if isinstance(v, dict) else "-"


def row(label, task, rule, r) -> str:
  lo, hi = r["success_ci95"]
  return (f"| {label} | {task} | {rule} | {r['episodes']} |"
          f" {r['success_rate']:.3f} ({lo:.3f}-{hi:.3f}) |"
          f" {r['reached_rate']:.3f} | {r['falls']} |"
          f" {_m(r, 'peak_speed_last_metre')} |"
          f" {_m(r, 'peak_speed_flight')} | {_m(r, 'time_to_stop_s')} |"
          f" {_m(r, 'seat_aw_z')} / {_m(r, 'seat_aw_z', 'max')} |"
          f" {_m(r, 'seat_av')} |")


HEADER = ("| policy | task | success rule | episodes | success (95 % CI) |"
          " reached | falls | peak speed, last metre m/s | peak speed, flight"
          " m/s | time to stop s | seat a_w z mean / worst m/s^2 |"
          " seat a_v m/s^2 |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
          " --- |")


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--policy", action="append", required=True, type=_policy,
                 help="LABEL=TASK=PATH")
  p.add_argument("--episodes", type=int, default=40)
  p.add_argument("--workers", type=int, default=2)
  p.add_argument("--rule", action="append", choices=tuple(RULES),
                 help="(default: both)")
  p.add_argument("--out", type=pathlib.Path,
                 default=ROOT / "experiments" / "arrival" / "compare.md")
  args = p.parse_args()
  lines, reports = [HEADER], {}
  for label, task, path in args.policy:
    for rule in args.rule or RULES:
      r = evaluate_rule(path, task, rule, args.episodes, args.workers)
      reports[f"{label}/{rule}"] = r
      lines.append(row(label, task, rule, r))
      print(lines[-1], flush=True)
  cmd = " ".join(["python experiments/arrival/compare.py"] + sys.argv[1:])
  args.out.write_text("Written by\n\n    " + cmd + "\n\n" + "\n".join(lines)
                      + "\n")
  args.out.with_suffix(".json").write_text(
      evaluate.to_json(reports))
  print(f"wrote {args.out}")


if __name__ == "__main__":
  main()
