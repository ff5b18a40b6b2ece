"""How long the open-loop TG, and the TG under exploration noise, stays up.

  python experiments/gait_stability/gait_stability.py [--episodes 8] [--level 7]

Runs the ascent env in C MuJoCo (quadchair.cpu_sim) at a curriculum level
(7: 57 kg passenger, 7 m goal, before any kick) with zero actions and with
Gaussian action noise of the PPO presets' initial std, for several control
settings, and prints the median number of decisions (50 Hz) before a fall
(capped at --decisions). This is what PPO starts from: the longer random
exploration survives, the more it learns per sample.
"""

import argparse
import json

import jax
import numpy as np

from quadchair import config
from quadchair import cpu_sim

VARIANTS = {
    "TG + IK at 50 Hz (tg_dt 0.02)": [("env.tg_dt", "0.02"),
                                       ("env.residual_filter_s", "0.0")],
    "TG + IK at 200 Hz (tg_dt 0.005)": [("env.tg_dt", "0.005"),
                                         ("env.residual_filter_s", "0.0")],
    "200 Hz + residual low-pass 0.05 s": [("env.tg_dt", "0.005"),
                                           ("env.residual_filter_s", "0.05")],
    "200 Hz + residual low-pass 0.1 s": [("env.tg_dt", "0.005"),
                                          ("env.residual_filter_s", "0.1")],
}


def survival(overrides, std, level, episodes, decisions):
  cfg = config.apply_overrides(config.load_preset("ascent"), overrides)
  sim = cpu_sim.CpuSim(cfg.env)
  rng = np.random.default_rng(0)
  lengths = []
  for ep in range(episodes):
    sim.reset(jax.random.PRNGKey(ep), level=level)
    n = 0
    for n in range(1, decisions + 1):
      action = rng.normal(size=sim.env.action_size) * std
      _, out, _ = sim.step(action.astype(np.float32))
      if bool(out["fell"]):
        break
    lengths.append(n)
  return lengths


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--episodes", type=int, default=8)
  p.add_argument("--level", type=int, default=7)
  p.add_argument("--decisions", type=int, default=300)
  p.add_argument("--json")
  args = p.parse_args()
  std = float(config.load_preset("ascent").ppo.init_noise_std)
  rows = []
  print(f"| control | zero action | action noise std {std} |")
  print("| --- | --- | --- |")
  for name, over in VARIANTS.items():
    zero = survival(over, 0.0, args.level, args.episodes, args.decisions)
    noisy = survival(over, std, args.level, args.episodes, args.decisions)
    rows.append({"variant": name, "zero": zero, "noisy": noisy})
    print(f"| {name} | {np.median(zero):.0f} | {np.median(noisy):.0f} |",
          flush=True)
  if args.json:
    with open(args.json, "w", encoding="utf-8") as f:
      json.dump(rows, f, indent=1)


if __name__ == "__main__":
  main()
