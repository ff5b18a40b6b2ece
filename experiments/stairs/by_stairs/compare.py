"""The table of experiments/stairs/by_stairs/README.md from its files.

For each run (`pooled`: one curriculum table for the whole mix; `by_stairs`:
a row per staircase) and staircase: the env steps at which the frontier
first reached each level, the training success of that staircase's
episodes over the run's last 1.5M env steps, and the evaluator's success
(40 episodes) on its export.

    python experiments/stairs/by_stairs/compare.py
"""

import json
import pathlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
STAIRS = ("straight", "steep_18", "steep_20", "narrow")
RUNS = ("pooled", "by_stairs")


def rows(run: str) -> list[dict]:
  path = HERE / f"curve_{run}.jsonl"
  return [json.loads(line) for line in path.read_text().splitlines()]


def reached(curve: list[dict], key: str) -> dict[int, float]:
  """Level -> env steps (M) at which `key` (a frontier) first reached it."""
  first = {}
  for r in curve:
    if r.get(key) is None:
      continue
    for level in range(int(r[key]) + 1):
      first.setdefault(level, r["env_steps"] / 1e6)
  return first


def top_level(curve: list[dict]) -> int:
  return max(int(k.rsplit("_L", 1)[1]) for k in curve[-1]
             if k.startswith("curriculum/share_L"))


def training_success(curve: list[dict], name: str, since: float) -> str:
  v = [r[f"stairs/{name}/success"] for r in curve
       if r["env_steps"] >= since and r.get(f"stairs/{name}/success")
       is not None]
  return f"{np.mean(v):.2f} ({min(v):.2f}-{max(v):.2f})"


def evaluator(run: str, name: str) -> str:
  r = json.loads((HERE / f"eval_{run}_{name}.json").read_text())
  lo, hi = r["success_ci95"]
  return f"{r['success_rate']:.3f} ({lo:.3f}-{hi:.3f})"


def main():
  print("| run | staircase | frontier: top reached (M env steps) | level"
        " at the end | training success, last 1.5M | evaluator, 40 episodes"
        " |")
  print("| --- | --- | --- | --- | --- | --- |")
  for run in RUNS:
    curve = rows(run)
    since = curve[-1]["env_steps"] - 1.5e6
    for name in STAIRS:
      key = (f"curriculum/{name}/frontier" if run == "by_stairs"
             else "curriculum/frontier")
      first = reached(curve, key)
      top = max(first)
      at = (f"{first[top]:.2f}" if top == top_level(curve) else
            f"not reached (level {top} at {first[top]:.2f})")
      print(f"| {run} | {name} | {at} | {curve[-1][key]:.0f} |"
            f" {training_success(curve, name, since)} |"
            f" {evaluator(run, name)} |")


if __name__ == "__main__":
  main()
