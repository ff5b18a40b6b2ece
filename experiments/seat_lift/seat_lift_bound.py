"""What an ideal active seat lift could do for seat a_w z (issue 18).

  python experiments/seat_lift/seat_lift_bound.py [--episodes 10]
      [--cutoff 0.3 0.5 1] [--tilt-leveling]
      [--policy ascent=models/policies/ascent]

The shipped policies shake the seat at a_w z of 8-11 m/s^2, and no reward
weight tried so far brings that near issue 18's 1.0 target: the gait's
touchdowns at 3-4 Hz sit where Wk weighs most. A seat on a vertical lift
that follows a low-passed copy of its mount's height would isolate the
passenger from them. Before building one (a joint, a servo, a controller),
this bounds what it can give and how much stroke it needs.

For each episode (quadchair.evaluate's Worker: C MuJoCo, deterministic
actions, full difficulty) it records the seat's vertical acceleration a
(seat axes, gravity removed, every physics step) and treats it as the
mount's motion under a lift whose seat follows H(s) of it:

  H(s) = (3 w^2 s + w^3) / (s + w)^3,   w = 2 pi cutoff,

a third-order low-pass that follows a ramp without lag (the flight's
steady climb costs no stroke) and falls as 1/f^2 above the cutoff. The
seat's acceleration is then H applied to a, and the stroke (mount height
less seat height) is G(s) = s / (s + w)^3 applied to a: both proper
filters, so no double integration drifts. Reported per cutoff: the seat's
a_w z (ISO 2631-1 Wk, quadchair.comfort) before and after, and the peak
stroke.

It is a bound, not a design: the lift is ideal (it tracks H exactly, with
no servo lag and no force limit), the robot does not feel its reaction
(the passenger's 57 kg moving on it would rock the trunk), and the record
is the policy's as it walked without a lift.
"""

import argparse
import json
import math
import pathlib
import sys

import numpy as np
from scipy import signal

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import comfort  # pylint: disable=wrong-import-position
from quadchair import evaluate  # pylint: disable=wrong-import-position


def lift_filters(cutoff_hz: float, fs: float):
  """(seat sos, stroke sos) of the ideal lift at `cutoff_hz`, rate `fs`."""
  w = 2.0 * math.pi * cutoff_hz
  den = np.poly([-w, -w, -w])  # (s + w)^3
  seat = signal.bilinear([3.0 * w * w, w ** 3], den, fs)
  stroke = signal.bilinear([1.0, 0.0], den, fs)
  return signal.tf2sos(*seat), signal.tf2sos(*stroke)


def aw_z(acc_z, fs: float) -> float:
  """ISO 2631-1 Wk-weighted r.m.s. (m/s^2) of a vertical record."""
  return float(comfort.rms(comfort.weight(acc_z, fs, "Wk")))


def bound(acc_z, fs: float, cutoffs) -> dict:
  """a_w z before, and per cutoff after the ideal lift, with its stroke."""
  out = {"aw_z": aw_z(acc_z, fs)}
  for f in cutoffs:
    seat_sos, stroke_sos = lift_filters(f, fs)
    seat = signal.sosfilt(seat_sos, acc_z)
    stroke = signal.sosfilt(stroke_sos, acc_z)
    out[f"aw_z_lift{f:g}"] = aw_z(seat, fs)
    out[f"stroke_peak_m_lift{f:g}"] = float(np.max(np.abs(stroke)))
  return out


def run(policies: dict, episodes: int, cutoffs, tilt: bool) -> list[dict]:
  rows = []
  extra = (("chair.tilt_leveling", "True"),) if tilt else ()
  for task, policy in policies.items():
    worker = evaluate.Worker(policy, evaluate.Scenario(task, extra=extra))
    fs = 1.0 / worker.sim.model.opt.timestep
    for seed in range(episodes):
      traces = {}
      row = worker.episode(seed, traces=traces)
      b = bound(np.asarray(traces["seat_acc"])[:, 2], fs, cutoffs)
      rows.append({"task": task, "seed": seed, "success": row["success"],
                   **b})
      print(json.dumps(rows[-1]), flush=True)
  return rows


def table(rows, cutoffs) -> str:
  head = ("| task | episodes | success | seat a_w z, as walked (m/s^2) | "
          + " | ".join(f"after a {f:g} Hz lift: a_w z (m/s^2) / peak stroke"
                       " (cm)" for f in cutoffs) + " |")
  lines = [head, "| " + " | ".join(["---"] * (4 + len(cutoffs))) + " |"]
  for task in dict.fromkeys(r["task"] for r in rows):
    rs = [r for r in rows if r["task"] == task]
    cells = [f"{np.mean([r[f'aw_z_lift{f:g}'] for r in rs]):.2f} /"
             f" {100 * np.max([r[f'stroke_peak_m_lift{f:g}'] for r in rs]):.1f}"
             for f in cutoffs]
    lines.append(
        f"| {task} | {len(rs)} | {sum(r['success'] for r in rs)} |"
        f" {np.mean([r['aw_z'] for r in rs]):.2f} | " + " | ".join(cells)
        + " |")
  return "\n".join(lines)


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--episodes", type=int, default=10)
  p.add_argument("--cutoff", type=float, nargs="+", default=[0.3, 0.5, 1.0],
                 help="lift cutoff frequencies (Hz)")
  p.add_argument("--tilt-leveling", action="store_true",
                 help="evaluate with chair.tilt_leveling on")
  p.add_argument("--policy", action="append", default=None,
                 help="TASK=PATH (default: the shipped policies)")
  p.add_argument("--json", type=pathlib.Path, default=None)
  args = p.parse_args(argv)
  if args.episodes < 1 or any(f <= 0 for f in args.cutoff):
    raise SystemExit("--episodes >= 1 and --cutoff > 0 Hz")
  policies = {}
  for spec in args.policy or [f"{t}=models/policies/{t}"
                              for t in ("ascent", "descent")]:
    task, sep, path = spec.partition("=")
    if not sep or task not in ("ascent", "descent"):
      raise SystemExit(f"--policy {spec!r}: give TASK=PATH")
    policies[task] = pathlib.Path(path)
  rows = run(policies, args.episodes, args.cutoff, args.tilt_leveling)
  if args.json:
    args.json.write_text(json.dumps(rows, indent=1))
  print(table(rows, args.cutoff))
  return 0


if __name__ == "__main__":
  sys.exit(main())
