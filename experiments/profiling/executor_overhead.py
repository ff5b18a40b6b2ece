"""What an executor adds per episode: the pool and Ray, side by side.

  python experiments/profiling/executor_overhead.py models/policies/ascent \
      --episodes 12 --workers 1 2 [--episode-s 2] [--out overhead.json]

Runs the same seeded episodes on each executor (quadchair.executor) for
each worker count, interleaved so that both see the same machine load.
Per run: `first_s`, map start to the first result (processes, policy
shipping, Worker build, compilation, one episode); `total_s`, to the last;
`compute_s`, an episode's own compute after the first (`wall_s`, measured
inside its worker). With one worker, the gap between two results less the
episode's compute is the executor's overhead per episode; with more,
episodes overlap and the gaps cannot be split that way. Every run's rows
must equal the first run's (timing aside), or it stops.
"""

import argparse
import json
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import evaluate  # pylint: disable=wrong-import-position
from quadchair import executor  # pylint: disable=wrong-import-position


def measure(ex, job, seeds, workers: int) -> tuple[dict, list]:
  """(timings, rows by seed) of one map of `seeds` on `ex`."""
  t0 = time.monotonic()
  arrived, rows = [], []
  for _, row in ex.map(job, seeds):
    arrived.append(time.monotonic() - t0)
    rows.append(row)
  compute = sum(r["wall_s"] for r in rows[1:]) / (len(rows) - 1)
  gap = (arrived[-1] - arrived[0]) / (len(rows) - 1)
  return {"workers": workers, "episodes": len(seeds),
          "first_s": arrived[0], "total_s": arrived[-1],
          "compute_s": compute,
          "overhead_s": gap - compute if workers == 1 else None,
          "load": open("/proc/loadavg").read().split()[:3]}, sorted(
              rows, key=lambda r: r["seed"])


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("policy")
  p.add_argument("--episodes", type=int, default=12)
  p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
  p.add_argument("--episode-s", type=float, default=2.0,
                 help="simulated seconds per episode (env.episode_length_s)")
  p.add_argument("--out", type=pathlib.Path)
  args = p.parse_args()
  task = json.loads((pathlib.Path(args.policy) / "meta.json").read_text())[
      "config"]["env"]["task"]
  scenario = evaluate.Scenario(
      task, extra=(("episode_length_s", str(args.episode_s)),))
  job = evaluate.episode_job(args.policy, scenario)
  if args.episodes < 2:
    p.error("--episodes must be at least 2")
  seeds = list(range(args.episodes))
  runs, first = [], None
  for workers in args.workers:
    for name in executor.EXECUTORS:
      with executor.create(name, workers) as ex:
        timing, rows = measure(ex, job, seeds, workers)
      same = [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
      first = first or same
      if json.dumps(same) != json.dumps(first):
        sys.exit(f"{name} with {workers} workers: rows differ")
      runs.append({"executor": name, **timing})
      print(json.dumps(runs[-1]), flush=True)
  if args.out:
    args.out.write_text(json.dumps(runs, indent=1))


if __name__ == "__main__":
  main()
