"""Does the env's comfort term rank gaits as ISO 2631-1 does? On the CPU.

  python experiments/comfort_reward/comfort_reward.py [--config=ascent]
      [--seeds 8] [--max-seconds 8] [--config.KEY=VALUE]

The shaping term `comfort` (quadchair/rewards.py) is the square of the
seat's Wk-weighted vertical acceleration as the jitted env estimates it per
decision: a second difference of the seat site's position, projected on the
seat's z axis, through the 50 Hz streaming Wk filter. The evaluator measures
the seat a_w z offline: the seat accelerometer, every physics step, through
the offline Wk (quadchair/comfort.py). This script runs both on the same
C MuJoCo episodes (quadchair.cpu_sim.CpuSim, zero action: the open-loop
gait) for the gait variants below, at a flat scene with the 57 kg passenger
and the full goal distance, and prints per variant:

  proxy       sqrt of the term's per-second mean inside the env (m/s^2)
  offline     ISO 2631-1 seat a_w z of the same episodes (m/s^2), which
              needs 2 s of record: both are averaged over the episodes
              that last that long ("paired")
  the per-second means of the preset's other non-one-off reward terms, and
  the comfort penalty per second at a few candidate scales next to what
  moving earns over standing still (the task terms of the variant minus
  those of a robot at rest facing its goal);

then the Spearman rank correlation of the proxy with the offline a_w z over
the variants (means over their paired episodes) and over the paired
episodes.
"""

import argparse
import itertools
import math
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
# The imports below need the repository root on the path first.
# pylint: disable=wrong-import-position

import jax
import numpy as np
from scipy import stats

from quadchair import comfort
from quadchair import config
from quadchair import cpu_sim
from quadchair import curriculum
from quadchair import rewards

# pylint: enable=wrong-import-position

SHAPES = ("sine", "spline")
FREQUENCIES = (1.2, 1.5)  # Hz, gait.frequency
HEIGHTS = (0.15, 0.2)  # m, gait.height (swing apex)
RISER = 0.0  # m: a flat scene
MASS = 57.0  # kg, the passenger at the curriculum's top
UNIT_SCALE = -1.0  # reward.scales.comfort while measuring: term = -reward
CANDIDATE_SCALES = (-0.03, -0.05, -0.1, -0.2, -0.3)
ONE_OFF = ("goal", "fall")
TASK_TERMS = ("lin_vel", "ang_vel", "base_motion", "progress")


def variant_config(cfg, shape, frequency, height):
  """`cfg` with one gait variant and the comfort term at UNIT_SCALE."""
  c = cfg.copy_and_resolve_references()
  c.env.gait.shape = shape
  c.env.gait.frequency = frequency
  c.env.gait.height = height
  c.env.reward.scales.comfort = UNIT_SCALE
  return c


def episode(sim: cpu_sim.CpuSim, seed: int, max_steps: int) -> dict:
  """One zero-action episode: the env's terms and the seat record."""
  env = sim.env
  goal = len(curriculum.goal_distances(env.config.curriculum)) - 1
  sim.reset(jax.random.PRNGKey(seed), level=0,
            overrides={"riser": RISER, "mass": MASS, "goal_index": goal})
  probe = comfort.SeatProbe(sim.model)
  acc = []
  sums = dict.fromkeys(rewards.PAPER_TERMS + rewards.SHAPING_TERMS, 0.0)
  zero = np.zeros(env.action_size, np.float32)
  record = lambda d: acc.append(probe.acceleration(d))
  for step in range(1, max_steps + 1):
    _, out, _ = sim.step(zero, after_physics=record)
    for k, v in out["terms"].items():
      sums[k] += float(v)
    if bool(out["done"]):
      break
  seconds = step * env.config.ctrl_dt
  try:
    aw_z = comfort.assess(np.array(acc),
                          1.0 / sim.model.opt.timestep)["aw_z"]
  except comfort.ComfortError:  # shorter than the weightings need
    aw_z = math.nan
  end = ("success" if out["success"] else "fell" if out["fell"]
         else "timeout" if out["timeout"] else "cap")
  per_s = {k: v / seconds for k, v in sums.items() if k not in ONE_OFF}
  return {
      "seed": seed, "end": end, "length_s": seconds,
      "term_mean": per_s.pop("comfort") / UNIT_SCALE,  # (m/s^2)^2
      "offline_aw_z": aw_z, "per_s": per_s,
  }


def run_variant(cfg, variant, seeds: int, max_seconds: float):
  """All seeds of one variant, in a fresh CpuSim (the gait is static)."""
  c = variant_config(cfg, *variant)
  sim = cpu_sim.CpuSim(c.env)
  max_steps = min(sim.env.episode_steps,
                  int(round(max_seconds / c.env.ctrl_dt)))
  return variant, [episode(sim, s, max_steps) for s in range(seeds)]


def variant_name(variant) -> str:
  shape, frequency, height = variant
  return f"{shape} {frequency:g} Hz {100 * height:g} cm"


def table(header, rows) -> str:
  lines = ["| " + " | ".join(header) + " |",
           "| " + " | ".join("---" for _ in header) + " |"]
  lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
  return "\n".join(lines)


def paired(eps) -> list[dict]:
  """The episodes long enough for the offline measure (2 s)."""
  return [e for e in eps if math.isfinite(e["offline_aw_z"])]


def summarize(results):
  """Per variant: outcomes, the terms per s (all episodes), and the proxy
  and offline a_w z (m/s^2, means over the `paired` episodes)."""
  rows = []
  for variant, eps in results:
    both = paired(eps)
    mean = lambda k, es: (float(np.mean([e[k] for e in es])) if es
                          else math.nan)
    ends = {k: sum(e["end"] == k for e in eps)
            for k in ("success", "fell", "timeout", "cap")}
    terms = {k: float(np.mean([e["per_s"][k] for e in eps]))
             for k in eps[0]["per_s"]}
    rows.append({
        "variant": variant_name(variant), "n": len(eps), "ends": ends,
        "length_s": float(np.mean([e["length_s"] for e in eps])),
        "term_mean": mean("term_mean", eps),
        "proxy_aw": float(np.mean([math.sqrt(e["term_mean"]) for e in both]))
                    if both else math.nan,
        "offline_aw_z": mean("offline_aw_z", both),
        "paired_n": len(both),
        "terms": terms,
    })
  return rows


def comparison_table(rows) -> str:
  header = ["variant", "success/fell/cap", "length s", "paired episodes",
            "proxy a_w m/s^2", "offline a_w z m/s^2", "proxy / offline",
            "rank proxy", "rank offline"]
  ok = [r for r in rows if r["paired_n"]]
  rank = lambda k: {r["variant"]: i + 1 for i, r in
                    enumerate(sorted(ok, key=lambda r: r[k]))}
  rank_p, rank_o = rank("proxy_aw"), rank("offline_aw_z")
  out = []
  for r in rows:
    e, v = r["ends"], r["variant"]
    out.append([
        v, f"{e['success']}/{e['fell']}/{e['timeout'] + e['cap']}",
        f"{r['length_s']:.1f}", r["paired_n"], f"{r['proxy_aw']:.2f}",
        f"{r['offline_aw_z']:.2f}",
        f"{r['proxy_aw'] / r['offline_aw_z']:.2f}", rank_p.get(v, "-"),
        rank_o.get(v, "-"),
    ])
  return table(header, out)


def terms_table(rows) -> str:
  names = list(rows[0]["terms"])
  header = (["variant", "comfort term (m/s^2)^2"] + names
            + ["sum of these"])
  out = []
  for r in rows:
    t = r["terms"]
    out.append([r["variant"], f"{r['term_mean']:.1f}"]
               + [f"{t[k]:.2f}" for k in names]
               + [f"{sum(t.values()):.2f}"])
  return table(header, out)


def still_task_per_s(reward_cfg) -> float:
  """TASK_TERMS per second of a robot at rest facing its goal (scaled)."""
  zero = np.zeros(3, np.float32)
  paper = rewards.paper_terms(reward_cfg, zero, zero, np.array([1.0, 0.0]),
                              0.0, False, False)
  # progress, the one shaping term of TASK_TERMS, is 0 at rest
  return sum(reward_cfg.scales[k] * float(paper[k]) for k in TASK_TERMS
             if k in paper) / rewards.PAPER_DECISION_DT


def moving_margin(rows, still: float) -> list[float]:
  """Per variant, TASK_TERMS per second beyond standing still's."""
  return [sum(r["terms"][k] for k in TASK_TERMS) - still for r in rows]


def scale_table(rows, margin) -> str:
  """Comfort penalty per second at candidate scales, against the margin
  that moving earns over standing still."""
  proxy = [r["term_mean"] for r in rows]
  out = []
  for s in CANDIDATE_SCALES:
    pen = [s * p for p in proxy]
    left = [m + p for m, p in zip(margin, pen)]
    out.append([
        f"{s:g}", f"{min(pen):.2f} .. {max(pen):.2f}",
        f"{max(pen) - min(pen):.2f}",
        f"{min(left):.2f} .. {max(left):.2f}",
    ])
  header = ["scale", "comfort per s (range over variants)",
            "its spread over variants",
            "margin over standing still, with comfort (range)"]
  return table(header, out)


def correlations(results, rows) -> str:
  ok = [r for r in rows if r["paired_n"]]
  rho_v, p_v = stats.spearmanr([r["proxy_aw"] for r in ok],
                               [r["offline_aw_z"] for r in ok])
  eps = [e for _, es in results for e in paired(es)]
  rho_e, p_e = stats.spearmanr([e["term_mean"] for e in eps],
                               [e["offline_aw_z"] for e in eps])
  return (f"Spearman rho, proxy vs offline a_w z: over the {len(ok)}"
          f" variants with paired episodes (means) {rho_v:.3f} (p ="
          f" {p_v:.2g}); over the {len(eps)} paired episodes {rho_e:.3f}"
          f" (p = {p_e:.2g}).")


def parse(argv):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--config", default="ascent", help="preset name or path")
  p.add_argument("--seeds", type=int, default=8)
  p.add_argument("--max-seconds", type=float, default=8.0,
                 help="episode cap (s of simulated time)")
  args, rest = p.parse_known_args(argv)
  try:
    overrides = config.overrides_from(rest)
  except config.ConfigError as e:
    p.error(str(e))
  cfg = config.apply_overrides(config.load_preset(args.config), overrides)
  return args, cfg


def main(argv=None):
  args, cfg = parse(sys.argv[1:] if argv is None else argv)
  t0 = time.monotonic()
  results = [run_variant(cfg, v, args.seeds, args.max_seconds)
             for v in itertools.product(SHAPES, FREQUENCIES, HEIGHTS)]
  print(f"{sum(len(e) for _, e in results)} episodes in"
        f" {time.monotonic() - t0:.0f} s", file=sys.stderr)
  rows = summarize(results)
  print(f"\n## Proxy vs offline ({cfg.name}, zero action, flat, {MASS:g} kg,"
        f" {args.seeds} seeds, cap {args.max_seconds:g} s)\n")
  print(comparison_table(rows))
  print(f"\n{correlations(results, rows)}")
  print("\n## Reward terms per second (preset scales; comfort unscaled)\n")
  print(terms_table(rows))
  still = still_task_per_s(cfg.env.reward)
  margin = moving_margin(rows, still)
  print(f"\n## Comfort penalty at candidate scales\n\nStanding still"
        f" earns {still:.2f} per s of {', '.join(TASK_TERMS)}; the variants"
        f" earn {min(margin):.2f} .. {max(margin):.2f} per s more without"
        " the comfort term.\n")
  print(scale_table(rows, margin))


if __name__ == "__main__":
  main()
