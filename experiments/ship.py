"""Ship trained policies: export, evaluate, and write their numbers down.

  python experiments/ship.py --run ascent=runs/cpu_ascent \
      --run descent=runs/cpu_descent [--force] [--cards-only] \
      [--staircases-only] --episodes 200 --cell-episodes 50 \
      [--stair-episodes 40] \
      --workers 2 [--mjx-episodes 16] [--machine "2-core CPU, C MuJoCo"] \
      [--eval-override chair.tilt_leveling=True] \
      [--executor ray [--ray-address HOST:PORT] [--retries 2]]

For each TASK=WORKDIR: exports the workdir's latest checkpoint to
models/policies/TASK (a shipped policy is replaced only with --force),
evaluates it with
`quadchair.evaluate` in C MuJoCo at full difficulty (the trained maximum
riser, the far landing, the heaviest passenger) over `--episodes` seeds,
then per riser (flat, 4, 8, 10, 12, 14, 16 cm) and per passenger (10,
35, 57, 80 kg) over `--cell-episodes`, then on each staircase of
`quadchair.stairs.EVALUATION_SET` (straight, L-shaped, spiral, steep and
narrow flights, with their pitch) over `--stair-episodes`
(`--staircases-only` runs only these for a shipped policy and adds them to
its eval.json; with `--staircases-from GRID_DIR` it reads them from an
evaluator grid of the same policy, e.g. experiments/stairs/grid.json's),
and writes the model card
(models/policies/TASK/README.md) and experiments/results.md from the
evaluator's reports (also kept as JSON next to them). No number in either
file is typed by hand: rerun this script to refresh them (`--cards-only`
rewrites the cards and results.md from the shipped eval.json, without
exporting or evaluating; results.md keeps the card of every shipped task,
shipped now or before). The episodes
run on this machine's process pool of `--workers`, or with `--executor
ray` on Ray actors (quadchair.executor); the numbers are the same.

`--eval-override KEY=VALUE` (env keys, as the evaluator's
--config.env.KEY=VALUE) sets what the policy does not command, such as the
chair's controller, in every evaluation (`TASK:KEY=VALUE`: in that task's
only, replacing a shared setting of the key); the card names each one, and
eval.json keeps them, so the CI replay (tests/test_shipped_policies.py)
evaluates the same system.
"""

import argparse
import dataclasses
import datetime
import json
import pathlib
import re
import shutil
import subprocess
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from quadchair import checkpoint  # pylint: disable=wrong-import-position
from quadchair import compat  # pylint: disable=wrong-import-position
from quadchair import executor as executor_lib  # pylint: disable=wrong-import-position
from quadchair import stairs  # pylint: disable=wrong-import-position
from quadchair.env import TASKS  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import evaluate  # pylint: disable=wrong-import-position

RISERS = (0.0, 0.04, 0.08, 0.10, 0.12, 0.14, 0.16)  # m
MASSES = (10.0, 35.0, 57.0, 80.0)  # kg
CI_SEEDS = 3  # episodes tests/test_shipped_policies.py replays in CI


def _commit() -> str:
  out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short",
                        "HEAD"], capture_output=True, text=True, check=False)
  return out.stdout.strip() or "?"


def _exported(out: pathlib.Path) -> str | None:
  """"COMMIT on DATE" from a shipped card: a rewritten card keeps when
  and from which code the policy was exported (and `_card_machine`, where
  it was trained)."""
  card = out / "README.md"
  text = card.read_text() if card.is_file() else ""
  found = re.search(r"Exported by experiments/ship.py at (\S+ on \S+);",
                    text)
  return found.group(1) if found else None


def _card_machine(out: pathlib.Path) -> str | None:
  """The machine a shipped card says the policy was trained on."""
  card = out / "README.md"
  text = card.read_text() if card.is_file() else ""
  found = re.search(r" envs\) on (.+?): [\d,]+ env steps in", text)
  return found.group(1) if found else None


def _wall_s(rows) -> float:
  """Training wall-clock (s) over every process of a run: time/wall
  restarts at each resume, so add each stretch's last value."""
  total, prev = 0.0, 0.0
  for r in rows:
    wall = r.get("time/wall", 0.0)
    if wall < prev:
      total += prev
    prev = wall
  return total + prev


def _training(workdir: pathlib.Path) -> dict:
  """Env steps, wall-clock and the last logged training metrics."""
  rows = [json.loads(l) for l in
          (workdir / "metrics.jsonl").read_text().splitlines() if l]
  last = rows[-1] if rows else {}
  return {
      "env_steps": last.get("env_steps"),
      "wall_s": _wall_s(rows),
      "training_success": last.get("episode/success"),
      "curriculum_level": last.get("curriculum/level"),
      "episode_length_s": last.get("episode/length"),
  }


def _evaluate(policy, task, episodes, workers, extra=(), executor=None,
              **overrides):
  """(report, rows) of `episodes` seeded episodes (seeds 0..N-1) on
  `executor`; the report also lists each seed's success."""
  scenario = evaluate.Scenario(task=task, extra=extra, **overrides)
  rows, meta = evaluate.run_episodes(policy, scenario, episodes, workers,
                                     seed=0, progress=False,
                                     executor=executor)
  report = evaluate.summarize(rows, scenario, meta)
  report["successes"] = [bool(r["success"]) for r in rows]
  return report, rows


def _override(text: str) -> tuple[str | None, str, str]:
  """(task or None for every task, key, value) from [TASK:]KEY=VALUE."""
  key, sep, value = text.partition("=")
  task, colon, bare = key.partition(":")
  if colon:
    key = bare
    if task not in TASKS:
      raise argparse.ArgumentTypeError(
          f"{text!r}: the task before ':' must be one of {', '.join(TASKS)}")
  if not sep or not key:
    raise argparse.ArgumentTypeError(
        f"{text!r}: give [TASK:]KEY=VALUE, e.g. chair.tilt_leveling=True")
  return (task if colon else None), key, value


def task_overrides(overrides, task: str) -> tuple:
  """The (key, value) pairs of `overrides` (`_override`'s triples) that
  apply to `task`, one per key where it first appears: a task's own
  setting replaces a shared one, and of two for one key the later wins."""
  merged = {}
  for t, k, v in sorted(overrides, key=lambda o: o[0] is not None):
    if t in (None, task):
      merged[k] = v
  return tuple(merged.items())


def _untrained(env_cfg: dict, extra) -> list:
  """The overrides that differ from the trained env config (a key it lacks
  included): what the card names as set for evaluation only."""
  def same(trained, raw):
    if isinstance(trained, bool) or raw in ("True", "False"):
      return str(trained) == raw
    try:
      return float(trained) == float(raw)
    except (TypeError, ValueError):
      return str(trained) == raw

  out = []
  for key, raw in extra:
    node = env_cfg
    for part in key.split("."):
      node = node.get(part) if isinstance(node, dict) else None
    if node is None or not same(node, raw):
      out.append((key, raw))
  return out


def ci_cell(risers) -> dict | None:
  """The highest riser whose every evaluated episode reached the goal: the
  scenario CI replays (its first CI_SEEDS seeds) to check the shipped
  policy still climbs it. A riser it climbs only sometimes is left out: on
  another CPU the same seed may round differently and end otherwise; so
  is one with episodes lost to dead workers."""
  done = [r for r, rep in risers
          if all(rep["successes"]) and not rep.get("failures")]
  return ({"riser": max(done), "seeds": list(range(CI_SEEDS))} if done
          else None)


def curve(workdir: pathlib.Path, name: str = "metrics.jsonl",
          every: int = 1_000_000) -> str:
  """The training curve from a metrics.jsonl, about one row per `every`
  env steps: curriculum level and riser, training success, falls,
  touches."""
  rows = [json.loads(l) for l in
          (workdir / name).read_text().splitlines() if l]
  picked, next_at = [], 0
  for r in rows:
    if r["env_steps"] >= next_at or r is rows[-1]:
      picked.append(r)
      next_at = r["env_steps"] + every
  fmt = lambda r, k, f: f.format(r[k]) if r.get(k) is not None else "-"
  lines = ["| env steps | mean level | mean riser cm | success | fall |"
           " touch | policy std |", "| --- | --- | --- | --- | --- | --- |"
           " --- |"]
  for r in picked:
    riser = (f"{100 * r['curriculum/riser']:.1f}"
             if r.get("curriculum/riser") is not None else "-")
    lines.append(
        f"| {r['env_steps']:,} | {fmt(r, 'curriculum/level', '{:.2f}')} |"
        f" {riser} | {fmt(r, 'episode/success', '{:.2f}')} |"
        f" {fmt(r, 'episode/fall', '{:.2f}')} |"
        f" {fmt(r, 'episode/touch', '{:.2f}')} |"
        f" {fmt(r, 'loss/policy_dist_mean_std', '{:.3f}')} |")
  return "\n".join(lines)


def lost(labelled) -> str:
  """A sentence naming the seeds whose worker died on every try, per
  (label, report) pair, or "" when none was lost."""
  parts = []
  for label, r in labelled:
    seeds = [str(f["seed"]) for f in r.get("failures", [])]
    if seeds:
      parts.append(f"{label}: seeds {', '.join(seeds)}")
  return ("Episodes lost to workers that died on every try (in no row"
          " above; rerun to fill them in): " + "; ".join(parts) + "."
          if parts else "")


def _ci(r: dict) -> str:
  lo, hi = r["success_ci95"]
  return f"{r['success_rate']:.3f} ({lo:.3f}-{hi:.3f})"


def _stat(r: dict, key: str, fmt="{:.2f}") -> str:
  v = r.get(key)
  return fmt.format(v["mean"]) if isinstance(v, dict) else "-"


def _rate(r: dict, key: str) -> str:
  v = r.get(key)
  return f"{v:.3f}" if isinstance(v, float) else "-"


def _row(label, r: dict) -> str:
  return (f"| {label} | {r['episodes']} | {_ci(r)} | {r['falls']} |"
          f" {r['timeouts']} | {_rate(r, 'reached_rate')} |"
          f" {_stat(r, 'peak_speed_last_metre')} |"
          f" {_stat(r, 'time_to_stop_s', '{:.1f}')} |"
          f" {_stat(r, 'time_to_goal_s', '{:.1f}')} |"
          f" {_stat(r, 'distance_made_good_m')} |"
          f" {_stat(r, 'seat_pitch_peak_deg', '{:.1f}')} |"
          f" {_stat(r, 'seat_pitch_from_set_flight_peak_deg', '{:.1f}')} |"
          f" {_stat(r, 'seat_aw_z')} | {_stat(r, 'seat_av')} |")


HEADER = ("| scenario | episodes | success: stopped in the goal (95 % CI) |"
          " falls | time-outs | reached the goal | peak speed in the last"
          " metre m/s | time to stop s | time to goal s | distance made"
          " good m | seat pitch peak deg |"
          " seat pitch from set posture on the flight, peak deg |"
          " seat a_w z m/s^2 |"
          " seat a_v m/s^2 |\n| --- | --- | --- | --- | --- | --- | --- |"
          " --- | --- | --- | --- | --- | --- | --- |")


# Issue 18's targets for the passenger.
AW_TARGET = 1.0  # m/s^2, ISO 2631-1 Wk-weighted seat a_w z
LEVEL_TARGET = 5.0  # deg, seat pitch from its set posture on the flight


def comfort_targets(full: dict) -> str:
  """A sentence: the full-difficulty comfort measures against the targets."""
  aw = full["seat_aw_z"]
  tilt = full["seat_pitch_from_set_flight_peak_deg"]

  def verdict(stat, target):
    return "met" if stat["max"] < target else "not met"

  return (
      f"Passenger comfort at full difficulty against issue 18's targets:"
      f" seat a_w z (ISO 2631-1 Wk) {aw['mean']:.2f} m/s^2 mean,"
      f" {aw['max']:.2f} worst episode, target < {AW_TARGET:g}:"
      f" {verdict(aw, AW_TARGET)}; seat pitch from its set posture on the"
      f" flight {tilt['mean']:.1f} deg mean peak, {tilt['max']:.1f} worst,"
      f" target within {LEVEL_TARGET:g}: {verdict(tilt, LEVEL_TARGET)}.")


def _started_from(meta: dict) -> dict | None:
  """{"path", "env_steps"} of the policy a fine-tune started from (read
  before the export replaces it), or None for a run from scratch."""
  start = meta.get("init_from")
  if isinstance(start, str):  # written before the steps were kept
    try:
      steps = checkpoint.load_policy(ROOT / start)[2].get("env_steps")
    except checkpoint.CheckpointError:
      steps = None
    start = {"path": start, "env_steps": steps}
  return start


def _steps(n) -> str:
  return f"{n:,}" if n is not None else "an unrecorded number of"


class ShipError(ValueError):
  """Bad ship input; the message says what to fix."""


def check_targets(runs, force: bool) -> None:
  """One-line errors before any work: a TASK=WORKDIR that is not one, or
  a shipped policy that would be replaced without --force."""
  for item in runs:
    task, eq, workdir = item.partition("=")
    if not eq or task not in TASKS:
      raise ShipError(f"--run {item!r}: give TASK=WORKDIR with TASK one of"
                      f" {', '.join(TASKS)}")
    checkpoint.load_policy(workdir)  # CheckpointError: one line
    shipped = ROOT / "models" / "policies" / task
    if (shipped / "meta.json").exists() and not force:
      raise ShipError(f"{shipped.relative_to(ROOT)} holds a shipped policy:"
                      " pass --force to replace it (its card goes too)")


def export_and_evaluate(task, workdir, out, args, executor=None):
  """Exports `workdir` to `out`, runs every evaluation and writes them to
  out/eval.json; returns (meta, where a fine-tune started, reports)."""
  _, params, meta = checkpoint.load_policy(workdir)
  start = _started_from(meta)
  checkpoint.export_policy(out, params, meta, overwrite=True)
  shutil.copyfile(pathlib.Path(workdir) / "metrics.jsonl",
                  out / "metrics.jsonl")
  train = _training(pathlib.Path(workdir))
  extra = task_overrides(args.eval_override, task)
  full, rows = _evaluate(out, task, args.episodes, args.workers, extra,
                         executor)
  risers = [(r, _evaluate(out, task, args.cell_episodes, args.workers,
                          extra, executor, riser=r)[0]) for r in RISERS]
  masses = [(m, _evaluate(out, task, args.cell_episodes, args.workers,
                          extra, executor, mass=m)[0]) for m in MASSES]
  staircases = evaluate_staircases(out, task, args, extra, executor)
  gap = None
  if args.mjx_episodes:  # the same seeds' episodes in MJX
    n = min(args.mjx_episodes, len(rows))
    mjx = evaluate.mjx_outcomes(out, evaluate.Scenario(task=task,
                                                       extra=extra),
                                [r["seed"] for r in rows[:n]])
    cpu = np.array([r["success"] for r in rows[:n]])
    gap = evaluate.sampling_gap(cpu, mjx)
  reports = {"full": full, "risers": dict(risers), "masses": dict(masses),
             "staircases": staircases, "mjx_gap": gap, "training": train,
             "ci": ci_cell(risers),
             "eval_override": [list(kv) for kv in extra]}
  (out / "eval.json").write_text(json.dumps(reports, indent=1,
                                            default=float))
  return meta, start, reports


def evaluate_staircases(out, task, args, extra=(), executor=None) -> dict:
  """{name: report} on every staircase of the evaluation set."""
  return {name: _evaluate(out, task, args.stair_episodes, args.workers,
                          extra, executor, stairs=name)[0]
          for name in stairs.EVALUATION_SET}


def grid_staircases(grid_dir: pathlib.Path, task: str, out: pathlib.Path,
                    extra) -> dict:
  """{name: report} from an evaluator grid's cells (`--grid-dir`, e.g. of
  experiments/stairs/grid.json) that ran this very policy (its weights'
  digest), with its card's settings, on a staircase of the set."""
  sha = checkpoint.fingerprint(checkpoint.load_policy(out)[1])
  found = {}
  for path in sorted((grid_dir / "cells").glob("*.json")):
    report = json.loads(path.read_text())
    key = report.get("cell_key") or {}
    cell = key.get("cell", {})
    if (cell.get("task") == task and key.get("policy_sha256") == sha
        and cell.get("stairs") in stairs.EVALUATION_SET
        and [tuple(kv) for kv in key.get("card_settings", [])]
        == list(extra) and not report.get("failed_episodes")):
      found[cell["stairs"]] = {k: v for k, v in report.items()
                               if k not in ("rows", "cell_key")}
  missing = [n for n in stairs.EVALUATION_SET if n not in found]
  if missing:
    raise ShipError(
        f"{grid_dir}: no finished cell of {task}'s shipped policy on"
        f" {', '.join(missing)}: run the grid (experiments/stairs/grid.json)"
        " for this policy first")
  return {n: found[n] for n in stairs.EVALUATION_SET}


def add_staircases(task, out: pathlib.Path, args, executor=None) -> dict:
  """The shipped policy's saved reports with its staircase cells, run now
  or read from `--staircases-from`'s grid, written into its eval.json (the
  other cells are kept)."""
  reports = saved_reports(out)
  extra = tuple(tuple(kv) for kv in reports["eval_override"])
  reports["staircases"] = (
      grid_staircases(args.staircases_from, task, out, extra)
      if args.staircases_from else
      evaluate_staircases(out, task, args, extra, executor))
  (out / "eval.json").write_text(json.dumps(reports, indent=1,
                                            default=float))
  return reports


def _staircase_label(name: str, r: dict) -> str:
  """"spiral (spiral, 10 x 16.0 cm risers on ...)" from its report."""
  st = r.get("staircase")
  return f"{name} ({evaluate.describe_staircase(st)})" if st else name


def saved_reports(out: pathlib.Path) -> dict:
  """A shipped policy's eval.json with its riser and mass keys as numbers
  again (JSON keeps them as strings)."""
  reports = json.loads((out / "eval.json").read_text())
  for key in ("risers", "masses"):
    reports[key] = {float(k): v for k, v in reports[key].items()}
  return reports


def ship(task, workdir, args, executor=None) -> str:
  """Ships `workdir` as models/policies/TASK and writes its card; with
  --cards-only, rewrites the card from the shipped eval.json instead."""
  out = ROOT / "models" / "policies" / task
  if args.cards_only or args.staircases_only:
    meta = checkpoint.load_policy(out)[2]
    start, reports = meta.get("init_from"), saved_reports(out)
    if args.staircases_only:
      reports = add_staircases(task, out, args, executor)
  else:
    meta, start, reports = export_and_evaluate(task, workdir, out, args,
                                               executor)
  full, train, gap = reports["full"], reports["training"], reports["mjx_gap"]
  rewrite = args.cards_only or args.staircases_only
  exported = (_exported(out) if rewrite else None) or (
      f"{_commit()} on {datetime.date.today().isoformat()}")
  machine = (_card_machine(out) if rewrite else None) or args.machine
  risers = list(reports["risers"].items())
  masses = list(reports["masses"].items())
  staircases = list(reports.get("staircases", {}).items())
  extra = tuple(tuple(kv) for kv in reports["eval_override"])
  cfg = meta["config"]
  untrained = _untrained(cfg["env"], extra)
  lines = [
      f"# {task} policy",
      "",
      (f"Fine-tuned from `{start['path']}` as it was then"
       f" ({_steps(start['env_steps'])} env steps) with `python -m"
       " quadchair.train"
       f" --config={cfg['name']} --init-from {start['path']}`" if start else
       f"Trained with `python -m quadchair.train --config={cfg['name']}`")
      + f" ({cfg['env']['reward']['preset']} reward preset,"
      f" env.backend={cfg['env'].get('backend')}, {cfg['ppo']['num_envs']}"
      f" envs) on {machine}: {train['env_steps']:,} env steps in"
      f" {train['wall_s'] / 3600:.1f} h of training. Exported by"
      f" experiments/ship.py at {exported}; the full config is in"
      " meta.json.",
      "",
      "Evaluated in C MuJoCo (`quadchair.evaluate`, deterministic actions,"
      " seeds 0..N-1) at full difficulty and per riser and passenger"
      + (", with " + ", ".join(f"`env.{k}={v}`" for k, v in untrained)
         + " (set for evaluation: the policy was trained without it)"
         if untrained else "") + ":",
      "",
      HEADER,
      _row("full difficulty", full),
      *[_row(f"riser {r * 100:.0f} cm", rep) for r, rep in risers],
      *[_row(f"passenger {m:.0f} kg", rep) for m, rep in masses],
      "",
      f"At the end of training: success {train['training_success']},"
      f" mean curriculum level {train['curriculum_level']}, mean episode"
      f" {train['episode_length_s']} s (training semantics: touches"
      " penalised, levels mixed).",
      "",
      comfort_targets(full),
  ]
  if staircases:
    lines += [
        "", f"Per staircase ({task}; the riser, the tread along the walking"
        " line and the pitch there; `python -m quadchair.evaluate"
        f" models/policies/{task} --stairs NAME`):", "", HEADER,
        *[_row(_staircase_label(n, rep), rep) for n, rep in staircases],
    ]
  gone = lost([("full difficulty", full),
               *[(f"riser {r * 100:.0f} cm", rep) for r, rep in risers],
               *[(f"passenger {m:.0f} kg", rep) for m, rep in masses],
               *[(f"staircase {n}", rep) for n, rep in staircases]])
  if gone:
    lines += ["", gone]
  lines += ["", "Training curve (metrics.jsonl here; training episodes,"
            " all levels mixed):", "", curve(out)]
  if gap:
    lines += ["", f"MJX vs C MuJoCo, {args.mjx_episodes} episodes each at"
              f" full difficulty: {json.dumps(gap)}"]
  card = "\n".join(lines) + "\n"
  (out / "README.md").write_text(card)
  return card


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--run", action="append", required=True,
                 help="TASK=WORKDIR, e.g. ascent=runs/cpu_ascent")
  p.add_argument("--episodes", type=int, default=200)
  p.add_argument("--cell-episodes", type=int, default=50)
  p.add_argument("--stair-episodes", type=int, default=40,
                 help="episodes on each staircase of the evaluation set")
  p.add_argument("--workers", type=int, default=2)
  p.add_argument("--mjx-episodes", type=int, default=0)
  p.add_argument("--machine", default="a 2-core CPU (C MuJoCo backend)")
  p.add_argument("--eval-override", action="append", default=[],
                 type=_override, metavar="KEY=VALUE",
                 help="env setting for every evaluation, e.g."
                 " chair.tilt_leveling=True")
  p.add_argument("--curve", action="append", default=[],
                 help="LABEL=WORKDIR: another run's training curve for"
                 " results.md (e.g. an earlier GPU run)")
  p.add_argument("--force", action="store_true",
                 help="replace the shipped policy (and card) of each task")
  p.add_argument("--cards-only", action="store_true",
                 help="no export or evaluation: rewrite each TASK's card and"
                 " results.md from its shipped eval.json (WORKDIR: the run"
                 " it was shipped from)")
  p.add_argument("--staircases-only", action="store_true",
                 help="evaluate only the staircase cells of each shipped"
                 " TASK, add them to its eval.json and rewrite its card")
  p.add_argument("--staircases-from", type=pathlib.Path, metavar="GRID_DIR",
                 help="with --staircases-only: read the cells from this"
                 " evaluator grid's results (the same policy's) instead")
  executor_lib.add_flags(p)
  args = p.parse_args()
  args.eval_override = tuple(args.eval_override)
  try:
    check_targets(args.run,
                  args.force or args.cards_only or args.staircases_only)
    with executor_lib.from_args(args, args.workers) as ex:
      for item in args.run:
        task, workdir = item.split("=", 1)
        ship(task, pathlib.Path(workdir), args, ex)
  except (ShipError, checkpoint.CheckpointError,
          executor_lib.ExecutorError) as e:
    print(f"error: {e}", file=sys.stderr)
    sys.exit(2)
  # Every shipped task's card, whichever this run replaced.
  cards = [(ROOT / "models" / "policies" / t / "README.md").read_text()
           for t in TASKS
           if (ROOT / "models" / "policies" / t / "README.md").is_file()]
  cmd = " ".join(["python experiments/ship.py"] + sys.argv[1:])
  text = ("# Results\n\nWritten by\n\n    " + cmd + "\n\nfrom the"
          " evaluator's reports (models/policies/*/eval.json). Each"
          " section is a shipped policy's model card (a task this command"
          " did not ship keeps the card it was shipped with).\n\n"
          + "\n".join(c.replace("# ", "## ", 1) for c in cards))
  for item in args.curve:  # kept as experiments/curves/LABEL.jsonl
    label, workdir = item.split("=", 1)
    kept = ROOT / "experiments" / "curves" / f"{label}.jsonl"
    kept.parent.mkdir(exist_ok=True)
    shutil.copyfile(pathlib.Path(workdir) / "metrics.jsonl", kept)
    text += (f"\n## Training curve: {label}\n\n(from"
             f" {kept.relative_to(ROOT)})\n\n{curve(kept.parent, kept.name)}"
             "\n")
  (ROOT / "experiments" / "results.md").write_text(text)
  print(text)


if __name__ == "__main__":
  main()
