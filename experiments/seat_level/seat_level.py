"""How level the chair keeps the passenger with a trained policy (issue 18).

  python experiments/seat_level/seat_level.py sweep --tau 0.2 0.1 0.05 0.02 \
      [--tilt-leveling] [--suspension] [--episodes 20] [--workers 2] \
      [--policy ascent=models/policies/ascent]
  python experiments/seat_level/seat_level.py table REPORT.json ...
  python experiments/seat_level/seat_level.py trace --task ascent [--tau 0.05] \
      [--tilt-leveling] [--seed 0]

The seat's pitch is set by the chair's levelling rule (quadchair/chair.py):
the arm follows the trunk's nose-up pitch through a first-order low-pass
of time constant `chair.pitch_filter_tau`; with `--tilt-leveling`
(`chair.tilt_leveling`) the seat-tilt joint takes the pitch the arm leaves;
with `--suspension` (`chair.suspension.enabled`) the seat rides its spring.
The policy does not command the seat, so how far it leaves its set posture
(the recline) on the flight is a property of that rule and of how the
policy rocks the trunk.

`sweep` evaluates each policy at full difficulty (quadchair.evaluate, C
MuJoCo, deterministic actions, seeds 0..N-1) once per filter constant, the
rest of the trained config unchanged, and writes one evaluator report per
cell under --out. `table` prints a markdown row per evaluator report:
success, seat pitch from its set posture (peak and r.m.s., over the
episode and on the flight, as `quadchair.evaluate` defines them), seat
pitch from level, the ISO 2631-1 seat a_w z and a_v, time to the goal. No
number is typed by hand: the tables in the study notes that cite it
(experiments/*/README.md) are this script's output. `trace` runs one
episode and prints the decisions on which the seat is furthest from its set
posture, with what the chair did there.
"""

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import evaluate  # pylint: disable=wrong-import-position
from quadchair import sensors  # pylint: disable=wrong-import-position

HEADER = (
    "| report | task | chair rule: pitch filter s, tilt, suspension |"
    " episodes |"
    " success (95 % CI)"
    " | seat pitch from set posture, peak / r.m.s. deg | the same on the"
    " flight deg | seat pitch from level, peak deg | seat a_w z m/s^2 |"
    " seat a_v m/s^2 | time to goal s |"
)


def chair_extra(tau: float | None, tilt: bool, sprung: bool = False) -> tuple:
  """Scenario overrides of the chair rule (none: as trained)."""
  extra = () if tau is None else (("chair.pitch_filter_tau", repr(tau)),)
  extra += (("chair.tilt_leveling", "True"),) if tilt else ()
  return extra + ((("chair.suspension.enabled", "True"),) if sprung else ())


def sweep(policies: dict, taus, tilt: bool, episodes: int, workers: int,
          out: pathlib.Path, sprung: bool = False) -> list[pathlib.Path]:
  """One evaluator report per (task, tau); returns their paths."""
  paths = []
  for task, policy in policies.items():
    for tau in taus:
      scenario = evaluate.Scenario(
          task, extra=chair_extra(float(tau), tilt, sprung))
      rows, meta = evaluate.run_episodes(policy, scenario, episodes, workers,
                                         0, progress=False)
      report = evaluate.summarize(rows, scenario, meta)
      report["policy"] = str(policy)
      path = out / (f"{task}_tau{tau:g}{'_tilt' if tilt else ''}"
                    f"{'_suspension' if sprung else ''}.json")
      path.parent.mkdir(parents=True, exist_ok=True)
      path.write_text(evaluate.to_json(report))
      print(row(path, report), flush=True)
      paths.append(path)
  return paths


def _chair_rule(report: dict) -> str:
  """The chair settings of a report (this script's or the evaluator CLI's,
  whose keys start with "env."), and its riser or passenger if set."""
  sc = report["scenario"]
  extra = {k.removeprefix("env."): v for k, v in sc.get("extra") or ()}
  tau = extra.get("chair.pitch_filter_tau")
  tilt = extra.get("chair.tilt_leveling") == "True"
  sprung = extra.get("chair.suspension.enabled") == "True"
  spring = ", ".join(f"{k.rsplit('.', 1)[1]} {v}" for k, v in extra.items()
                     if k.startswith("chair.suspension.")
                     and not k.endswith(".enabled"))
  where = "".join([f" ({spring})" if spring else "",f"; riser {sc['riser']:g} m" if sc.get("riser") else "",
                   f"; {sc['mass']:g} kg" if sc.get("mass") else ""])
  return (f"{float(tau):g}" if tau else "trained (0.2)") + (
      ", tilt" if tilt else "") + (", suspension" if sprung else "") + where


def row(path: pathlib.Path, report: dict) -> str:
  """One markdown table row for an evaluator report."""

  def mean(key, fmt):
    v = report.get(key)
    return fmt.format(v["mean"]) if v else "-"

  lo, hi = report["success_ci95"]
  return (
      f"| {path.name} | {report['scenario']['task']} | {_chair_rule(report)} |"
      f" {report['episodes']} | {report['success_rate']:.3f}"
      f" ({lo:.3f}-{hi:.3f}) |"
      f" {mean('seat_pitch_from_set_peak_deg', '{:.1f}')} /"
      f" {mean('seat_pitch_from_set_rms_deg', '{:.1f}')} |"
      f" {mean('seat_pitch_from_set_flight_peak_deg', '{:.1f}')} /"
      f" {mean('seat_pitch_from_set_flight_rms_deg', '{:.1f}')} |"
      f" {mean('seat_pitch_peak_deg', '{:.1f}')} |"
      f" {mean('seat_aw_z', '{:.2f}')} | {mean('seat_av', '{:.2f}')} |"
      f" {mean('time_to_goal_s', '{:.2f}')} |"
  )


def table(paths) -> str:
  lines = [HEADER, "| " + " | ".join(["---"] * 11) + " |"]
  for p in paths:
    p = pathlib.Path(p)
    try:
      report = json.loads(p.read_text())
    except (OSError, ValueError) as e:
      raise SystemExit(f"{p}: not an evaluator report ({e})") from None
    lines.append(row(p, report))
  return "\n".join(lines)


def trace(policy, task: str, tau: float | None, tilt: bool, seed: int,
          top: int = 8):
  """The `top` decisions furthest from the set posture, one line each."""
  import numpy as np  # pylint: disable=import-outside-toplevel

  scenario = evaluate.Scenario(task, extra=chair_extra(tau, tilt))
  worker = evaluate.Worker(policy, scenario)
  sim = worker.sim
  m, d = sim.model, sim.data
  arm_q, tilt_q = (m.joint(n).qposadr[0]
                   for n in ("chair_arm", "chair_seat_tilt"))
  arm_a = m.actuator("chair_arm").id
  recline = sim.env.config.chair.recline
  obs, rows = sim.reset(worker._key(seed)), []  # pylint: disable=protected-access
  while True:
    obs, out, info = sim.step(worker._policy(obs))  # pylint: disable=protected-access
    r = sim.last_readings
    trunk, _ = sensors.pitch_roll(np.asarray(r.rot))
    rows.append((float(r.pos[0]), float(trunk), d.ctrl[arm_a], d.qpos[arm_q],
                 d.actuator_force[arm_a], d.qpos[tilt_q],
                 float(out["seat_pitch"]) - recline))
    if bool(out["done"]):
      break
  a = np.array(rows)
  dt = sim.env.config.ctrl_dt
  lines = [f"{task} seed {seed}, tau {tau or 'trained'}"
           f"{', tilt levelling' if tilt else ''}: largest seat pitch"
           " from the set posture (deg; arm force N m, trunk x m)"]
  for i in sorted(np.argsort(-np.abs(a[:, 6]))[:top]):
    x, trunk, target, arm, force, tilt, dev = a[i]
    lines.append(
        f"t {dt * (i + 1):5.2f} s  x {x:5.2f}  trunk {np.degrees(trunk):5.1f}"
        f"  arm target {np.degrees(target):5.1f} arm {np.degrees(arm):5.1f}"
        f" force {force:4.0f}  seat tilt {np.degrees(tilt):5.1f}"
        f" (set {-np.degrees(recline):.1f})  from set {np.degrees(dev):5.1f}")
  lag = np.degrees(np.max(np.abs(a[:, 2] - a[:, 3])))
  lines.append(f"largest arm lag behind its target {lag:.1f} deg, largest"
               f" arm force {np.max(np.abs(a[:, 4])):.0f} N m")
  return "\n".join(lines)


def _policies(specs) -> dict:
  out = {}
  for spec in specs:
    task, sep, path = spec.partition("=")
    if not sep or task not in ("ascent", "descent"):
      raise SystemExit(f"--policy {spec!r}: give TASK=PATH, TASK ascent or"
                       " descent")
    out[task] = pathlib.Path(path)
  return out


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  sub = p.add_subparsers(dest="cmd", required=True)
  s = sub.add_parser("sweep", help="evaluate per pitch filter constant")
  s.add_argument("--tau", type=float, nargs="+", required=True)
  s.add_argument("--tilt-leveling", action="store_true",
                 help="the seat tilt takes the pitch the arm leaves")
  s.add_argument("--suspension", action="store_true",
                 help="the seat rides its spring (chair.suspension)")
  s.add_argument("--episodes", type=int, default=20)
  s.add_argument("--workers", type=int, default=1)
  s.add_argument("--policy", action="append", default=None,
                 help="TASK=PATH (default: the shipped policies)")
  s.add_argument("--out", type=pathlib.Path, default=ROOT / "runs/seat_level")
  t = sub.add_parser("table", help="markdown rows of evaluator reports")
  t.add_argument("reports", nargs="+")
  r = sub.add_parser("trace", help="one episode's largest departures")
  r.add_argument("--task", choices=("ascent", "descent"), required=True)
  r.add_argument("--tau", type=float, default=None)
  r.add_argument("--tilt-leveling", action="store_true")
  r.add_argument("--seed", type=int, default=0)
  r.add_argument("--policy", type=pathlib.Path, default=None)
  args = p.parse_args(argv)
  if args.cmd == "trace":
    policy = args.policy or ROOT / "models/policies" / args.task
    print(trace(policy, args.task, args.tau, args.tilt_leveling, args.seed))
    return 0
  if args.cmd == "table":
    print(table(args.reports))
    return 0
  if any(tau <= 0 for tau in args.tau):
    raise SystemExit("--tau: filter time constants must be > 0 s")
  specs = args.policy or [f"{t}=models/policies/{t}"
                          for t in ("ascent", "descent")]
  paths = sweep(_policies(specs), args.tau, args.tilt_leveling, args.episodes,
                args.workers, args.out, args.suspension)
  print(table(paths))
  return 0


if __name__ == "__main__":
  sys.exit(main())
