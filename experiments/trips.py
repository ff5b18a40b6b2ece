"""The whole trip with the shipped policies, over many seeds (issue 15.5).

  python experiments/trips.py --trips 20 --workers 2 [--riser 0.12] \
      [--task ascent --task descent] [--out runs/trips] [--stairs NAME] \
      [--executor ray [--ray-address HOST:PORT] [--retries 2]]

For each task, `quadchair.trip` (drive, detect the stairs, transform, climb,
transform back, drive on) with models/policies/TASK on the paper's straight
staircase, seeds 0..N-1, with the env settings the policy's card was
evaluated with (its eval.json's `eval_override`, such as the chair's
controllers and springs); seed 0 also records trip.mp4. Writes each trip's
report under OUT/TASK/SEED/ and the table (success with its 95 % Wilson
interval, how the failures ended, per-phase seat comfort) to
experiments/trips.md. No number in it is typed by hand: rerun this script.
A report already under OUT for the same export, riser, start noise,
ramp-down, card settings and trip rules (trip.RULES) is reused, so an
interrupted run resumes. The
trips run on this machine's process pool, or with `--executor ray` on Ray
actors (quadchair.executor), the policy loaded once per worker; what each
trip writes comes back here, whichever machine ran it.

`--stairs NAME` runs them on another named staircase (trip.named_trip_spec:
l_shaped, spiral_12, ...) at its own riser unless --riser, and keeps them
apart: reports under runs/trips_NAME, the table, with a row per trip (how
it ended, in which phase, the time in each), in
experiments/stairs/trips_NAME.md, seed 0's video as
experiments/stairs/figures/trip_NAME_TASK.mp4.
"""

import argparse
import collections
import json
import os
import pathlib
import shutil
import sys
import tempfile

# Before mujoco is imported (it reads it): trips render seed 0's video,
# here when one worker runs them in this process.
os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import checkpoint  # pylint: disable=wrong-import-position
from quadchair import evaluate  # pylint: disable=wrong-import-position
from quadchair import executor as executor_lib  # pylint: disable=wrong-import-position
from quadchair import stairs  # pylint: disable=wrong-import-position
from quadchair import trip  # pylint: disable=wrong-import-position

PHASES = ("drive", "to_walk", "climb", "settle", "to_wheel", "drive_goal")
STRAIGHT = "straight"  # the default staircase, whose outputs predate --stairs


def run_trip(state, item) -> tuple[dict, bytes | None]:
  """One trip in a worker: (its report, trip.mp4's bytes or None).

  `state`: trip.load_policy's (policy, env config); `item`: (TripConfig,
  the policy's name for the report). It runs in a scratch folder: the
  driver keeps what comes back under OUT.
  """
  policy, env_cfg = state
  cfg, name = item
  with tempfile.TemporaryDirectory() as tmp:
    report = trip.run(cfg, policy, env_cfg, tmp, name)
    video = pathlib.Path(tmp) / "trip.mp4"
    return report, (video.read_bytes() if video.is_file() else None)


def _kept(done: pathlib.Path, stamp: str) -> dict | None:
  """The report at `done` if it was made with `stamp`."""
  if not done.is_file():
    return None
  report = json.loads(done.read_text())
  return report if report.get("trips_stamp") == stamp else None


def _keep(report: dict, video: bytes | None, folder: pathlib.Path,
          stamp: str) -> dict:
  """Writes a trip's report.json (and trip.mp4) under `folder`."""
  folder.mkdir(parents=True, exist_ok=True)
  if video is not None:
    (folder / "trip.mp4").write_bytes(video)
    report["video"] = str(folder / "trip.mp4")
  report["trips_stamp"] = stamp
  (folder / "report.json").write_text(json.dumps(report, indent=1))
  return report


def run_task(task: str, args, executor) -> tuple[list, list]:
  """(reports in seed order, seeds lost to workers that died on every
  try) of `task`'s trips: kept reports reused, the rest run on
  `executor`."""
  policy_dir = args.policies / task
  overrides = checkpoint.card_settings(policy_dir)
  key = [_stamp(policy_dir), args.spec.riser, list(args.start_noise),
         args.settle_s, overrides, trip.RULES]
  if args.stairs != STRAIGHT:
    key.append(args.stairs)
  stamp = json.dumps(key)
  reports, todo = {}, []
  for seed in range(args.trips):
    report = _kept(args.out / task / str(seed) / "report.json", stamp)
    if report is not None:
      reports[seed] = report
      continue
    cfg = trip.TripConfig(
        task=task, spec=args.spec, seed=seed,
        fps=10.0 if seed == 0 and args.videos else 0.0,
        start_noise=tuple(args.start_noise),
        settle_s=args.settle_s, env_overrides=overrides)
    todo.append((cfg, str(policy_dir)))
  job = executor_lib.Job(
      trip.load_policy, (executor_lib.Policy(str(policy_dir)), task),
      run_trip)
  lost = []
  for (cfg, _), out in executor.map(job, todo) if todo else ():
    if isinstance(out, executor_lib.Failed):
      lost.append(cfg.seed)
    else:
      reports[cfg.seed] = _keep(*out, args.out / task / str(cfg.seed),
                                stamp)
  return [reports[s] for s in sorted(reports)], sorted(lost)


def _stamp(policy_dir: pathlib.Path) -> str:
  """The export's identity: its meta.json's env steps and array digests."""
  meta = json.loads((policy_dir / "meta.json").read_text())
  return json.dumps([meta.get("env_steps"), meta.get("sha256")],
                    sort_keys=True)


def failure_kind(report: dict) -> str:
  """The phase a failed trip ended in and the first words of why; the
  supervisor's rule where one stopped the trip."""
  acted = (report.get("supervisor") or {}).get("acted")
  if acted:
    return f"{acted['phase']}: supervisor, {acted['rule']}"
  reason = report["failure"] or ""
  phase = report["phases_run"][-1] if report["phases_run"] else "?"
  return f"{phase}: {' '.join(reason.split()[:6])}"


def _seat_a_w(reports, phase: str) -> str:
  vals = [r["phases"][phase]["seat_aw_z"] for r in reports
          if "seat_aw_z" in r["phases"].get(phase, {})]
  return f"{sum(vals) / len(vals):.2f} ({len(vals)})" if vals else "-"


def trip_rows(reports: list) -> list[str]:
  """A row per trip: its outcome (the failure's reason), the phase it
  ended in, each phase's duration (s)."""
  head = ["seed", "outcome", "ended in"] + [f"{p} (s)" for p in PHASES]
  rows = ["| " + " | ".join(head) + " |",
          "| " + " | ".join("---" for _ in head) + " |"]
  for r in reports:
    phases = r["phases_run"]
    outcome = "success" if r["success"] else r["failure"]
    times = [f"{r['phases'][p]['duration_s']:.2f}" if p in r["phases"]
             else "-" for p in PHASES]
    rows.append("| " + " | ".join(
        [str(r["seed"]), outcome, phases[-1] if phases else "-"] + times)
                + " |")
  return rows


def task_table(task: str, reports: list, riser: float, lost=(),
               stairs: str = STRAIGHT) -> str:
  n = len(reports)
  wins = sum(r["success"] for r in reports)
  lo, hi = evaluate.wilson(wins, n)
  ends = collections.Counter(failure_kind(r) for r in reports
                             if not r["success"])
  distinct = len({json.dumps([r["success"], r["failure"], r["time_s"],
                              r["final_xy"]]) for r in reports})
  where = "" if stairs == STRAIGHT else f"{stairs}, "
  lines = [
      f"## {task}, {where}riser {riser * 100:.0f} cm", "",
      f"Success {wins} of {n}: {wins / n:.2f} (95 % CI {lo:.2f}-{hi:.2f});"
      " video of seed 0: "
      f"{reports[0].get('video', 'none')}. Distinct trips (by outcome, end"
      f" time and end position): {distinct} of {n}."
      + (" Lost to workers that died on every try (in no count here):"
         f" seeds {', '.join(map(str, lost))}." if lost else ""), "",
      "| how failed trips ended | trips |", "| --- | --- |",
      *([f"| {k} | {v} |" for k, v in ends.most_common()]
        or ["| (none failed) | 0 |"]), "",
      "Seat weighted vertical acceleration a_w z (m/s^2, mean over the"
      " trips that ran the phase, their count in brackets):", "",
      "| " + " | ".join(PHASES) + " |",
      "| " + " | ".join("---" for _ in PHASES) + " |",
      "| " + " | ".join(_seat_a_w(reports, p) for p in PHASES) + " |",
  ]
  if stairs != STRAIGHT:
    lines += ["", "Each trip:", "", *trip_rows(reports)]
  return "\n".join(lines)


def _defaults(args):
  """Fills --out, --md and --videos by the staircase: the straight's keep
  their places, another's go next to experiments/stairs."""
  straight = args.stairs == STRAIGHT
  name = "" if straight else f"_{args.stairs}"
  if args.out is None:
    args.out = ROOT / "runs" / f"trips{name}"
  if args.md is None:
    args.md = ROOT / "experiments" / (
        "trips.md" if straight else f"stairs/trips{name}.md")
  if args.videos is None:
    args.videos = ROOT / "experiments" / (
        "figures" if straight else "stairs/figures")
  args.videos = pathlib.Path(args.videos) if args.videos else None
  args.video_prefix = "" if straight else f"{args.stairs}_"


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--task", action="append", choices=("ascent", "descent"))
  p.add_argument("--trips", type=int, default=20)
  p.add_argument("--workers", type=int, default=2)
  p.add_argument("--stairs", default=STRAIGHT, metavar="NAME",
                 help="a named staircase (trip.named_trip_spec; default:"
                 " straight)")
  p.add_argument("--riser", type=float, default=None,
                 help="m (default: the staircase's, 0.12 for straight)")
  p.add_argument("--start-noise", type=float, nargs=3,
                 default=(0.3, 0.1, 5.0), metavar=("X_M", "Y_M", "YAW_DEG"),
                 help="start drawn per seed within +- these of the nominal"
                 " start (default: 0.3 0.1 5)")
  p.add_argument("--settle-s", type=float, default=trip.SETTLE_S,
                 help="the post-climb TG ramp-down (s; default: trip's)")
  p.add_argument("--policies", type=pathlib.Path,
                 default=ROOT / "models" / "policies")
  p.add_argument("--out", type=pathlib.Path, default=None,
                 help="reports (default: runs/trips, runs/trips_NAME for"
                 " --stairs NAME)")
  p.add_argument("--md", type=pathlib.Path, default=None,
                 help="the table (default: experiments/trips.md,"
                 " experiments/stairs/trips_NAME.md for --stairs NAME)")
  p.add_argument("--videos", default=None,
                 help="where seed 0's trip.mp4 is kept as trip_TASK.mp4"
                 " (default: experiments/figures; for --stairs NAME,"
                 " experiments/stairs/figures as trip_NAME_TASK.mp4;"
                 " empty: no video is rendered)")
  executor_lib.add_flags(p)
  args = p.parse_args()
  _defaults(args)
  tasks = args.task or ["ascent", "descent"]
  by_task, lost = {}, {}
  try:
    args.spec = trip.named_trip_spec(args.stairs, args.riser)
    with executor_lib.from_args(args, args.workers) as ex:
      for t in tasks:
        by_task[t], lost[t] = run_task(t, args, ex)
  except (executor_lib.ExecutorError, trip.TripError,
          stairs.StairError) as e:
    print(f"error: {e}", file=sys.stderr)
    sys.exit(2)
  for t in tasks:  # seed 0's video, kept next to the table
    video = args.out / t / "0" / "trip.mp4"
    if args.videos and video.is_file():
      kept = args.videos / f"trip_{args.video_prefix}{t}.mp4"
      shutil.copyfile(video, kept)
      by_task[t][0]["video"] = str(kept.relative_to(ROOT))
  cmd = " ".join(["python experiments/trips.py"] + sys.argv[1:])
  x, y, yaw = args.start_noise
  on = "" if args.stairs == STRAIGHT else f" on {args.stairs}"
  text = (f"# Whole trips{on} with the shipped policies\n\nWritten by\n\n    "
          + cmd + "\n\nfrom `quadchair.trip`'s reports (OUT/TASK/SEED/"
          "report.json), policies from models/policies/, each with the env"
          " settings its card was evaluated with (eval.json's"
          " `eval_override`). Each seed starts"
          f" within +-{x:g} m along, +-{y:g} m across the corridor and"
          f" +-{yaw:g} deg of yaw of the nominal start; the post-climb TG"
          f" ramp-down takes {args.settle_s:g} s (the trip's default is"
          f" {trip.SETTLE_S:g} s;"
          " experiments/archive/trips_settle_1s.md holds the same ascent"
          " trips with the earlier 1 s).\n\n"
          + "\n\n".join(task_table(t, by_task[t], args.spec.riser, lost[t],
                                   args.stairs) for t in tasks) + "\n")
  args.md.write_text(text)
  (args.out / "summary.json").write_text(json.dumps(
      {t: [{k: r[k] for k in ("seed", "success", "failure", "time_s")}
           for r in by_task[t]] for t in tasks}, indent=1))
  print(text)


if __name__ == "__main__":
  main()
