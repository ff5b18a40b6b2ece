"""The metrics each env step logs, in `State.metrics`.

Per step: the reward terms (`reward/<name>`), the seat's attitude
(`seat/...`) and the env's curriculum parameters (`curriculum/...`). Per
ended episode: its flags, return, length and parameters (`episode/<key>`,
zero where the episode goes on, so the trainer's sum divided by the sum of
`episode/done` is a mean over ended episodes: `ppo.Trainer.summarize`).
Per population: what a reader needs to see the curriculum work
(`population`). Per staircase of a mix (env.mix): how many ended episodes
it held and how many succeeded (`stairs/<name>/episodes`, `/successes`;
the trainer logs their share and success rate). `zeros` gives reset's
metrics, the same keys and shapes.
"""

import jax
import jax.numpy as jp
import ml_collections

from quadchair import curriculum
from quadchair import rewards

EPISODE_KEYS = ("done", "success", "fall", "touch", "diverged", "timeout",
                "return", "length", "level", "riser", "distance", "mass",
                "seat_max_deg")


def zeros(c: ml_collections.ConfigDict) -> dict[str, jax.Array]:
  """Every metric `of_step` logs, at zero; `c`: the env config."""
  names = rewards.PAPER_TERMS + rewards.SHAPING_TERMS
  m = {f"reward/{k}": jp.zeros(()) for k in names}
  for k in EPISODE_KEYS:
    m[f"episode/{k}"] = jp.zeros(())
  for k in ("level", "riser", "distance", "mass"):
    m[f"curriculum/{k}"] = jp.zeros(())
  fresh = {"level": jp.zeros((), jp.int32), "stairs": jp.zeros((), jp.int32),
           "cur_table": curriculum.empty_table(c.curriculum, table_rows(c))}
  m.update({k: jp.zeros(()) for k in population(c, fresh)})
  m.update({k: jp.zeros(()) for k in staircases(c, fresh, jp.zeros(()),
                                                 jp.zeros(()))})
  m["seat/pitch"] = jp.zeros(())
  m["seat/roll"] = jp.zeros(())
  return m


def of_step(c: ml_collections.ConfigDict, info, out) -> dict[str, jax.Array]:
  """One step's metrics from the info after it and its outcome `out`
  (`outcome.Judge.outcome`)."""
  m = {f"reward/{k}": v for k, v in out["terms"].items()}
  d = out["done"].astype(jp.float32)
  values = {
      "done": d,
      "success": out["success"].astype(jp.float32),
      "fall": out["fell"].astype(jp.float32),
      "touch": out["touched"].astype(jp.float32),
      "diverged": out["diverged"].astype(jp.float32),
      "timeout": out["timeout"].astype(jp.float32),
      "return": info["episode_return"],
      "length": info["step"].astype(jp.float32) * c.ctrl_dt,
      "level": info["level"].astype(jp.float32),
      "riser": info["riser"],
      "distance": info["distance"],
      "mass": info["mass"],
      "seat_max_deg": jp.degrees(info["seat_max"]),
  }
  for k in EPISODE_KEYS:
    m[f"episode/{k}"] = values[k] * (d if k != "done" else 1.0)
  m["curriculum/level"] = info["level"].astype(jp.float32)
  m["curriculum/riser"] = info["riser"]
  m["curriculum/distance"] = info["distance"]
  m["curriculum/mass"] = info["mass"]
  m.update(population(c, info))
  m.update(staircases(c, info, d, values["success"]))
  m["seat/pitch"] = out["seat_pitch"]
  m["seat/roll"] = out["seat_roll"]
  return m


def staircases(c: ml_collections.ConfigDict, info, done,
               success) -> dict[str, jax.Array]:
  """Ended and successful episodes (0 or 1) per staircase of the mix."""
  m = {}
  for i, name in enumerate(c.mix.stairs):
    on = (info["stairs"] == i).astype(jp.float32)
    m[f"stairs/{name}/episodes"] = done * on
    m[f"stairs/{name}/successes"] = success * on
  return m


def table_rows(c: ml_collections.ConfigDict) -> int:
  """Rows of the curriculum table (`StairEnv.table_rows`); `c`: the env
  config."""
  return len(tuple(c.mix.stairs)) if c.curriculum.by_stairs else 0


def ended_stairs(c: ml_collections.ConfigDict, m) -> jax.Array:
  """The mix entry of each episode that ended in a step (int32; 0 where
  none ended), from that step's metrics `m`."""
  kind = sum(i * m[f"stairs/{name}/episodes"]
             for i, name in enumerate(c.mix.stairs))
  return jp.round(kind).astype(jp.int32)


def population(c: ml_collections.ConfigDict, info) -> dict[str, jax.Array]:
  """What a reader needs to see the curriculum work (a mean level
  saturates below the top once envs revisit lower levels): the share of
  envs on each level and at the top, the table's success rate per level
  and at the top, its episodes at the top, and the frontier. For a table
  kept per staircase, the per-level rates pool the staircases, the
  frontier and the top's success are the lowest staircase's (what the stop
  rule waits on), and each staircase logs its own
  (`curriculum/<name>/frontier`, `/top_success`)."""
  cc = c.curriculum
  n = curriculum.num_levels(cc)
  table = info["cur_table"]
  pooled = curriculum.pooled(table)
  rate = curriculum.success_rate(pooled)
  level = info["level"]
  frontier = curriculum.frontier(cc, table).astype(jp.float32)
  top_rate = curriculum.success_rate(table)[..., n - 1]
  m = {
      "curriculum/top_share": (level == n - 1).astype(jp.float32),
      "curriculum/top_success": jp.min(top_rate),
      "curriculum/top_episodes": jp.min(table.episodes[..., n - 1]),
      "curriculum/frontier": jp.min(frontier),
  }
  for i in range(n):
    m[f"curriculum/share_L{i}"] = (level == i).astype(jp.float32)
    m[f"curriculum/success_L{i}"] = rate[i]
  if curriculum.rows(table):
    for i, name in enumerate(c.mix.stairs):
      m[f"curriculum/{name}/frontier"] = frontier[i]
      m[f"curriculum/{name}/top_success"] = top_rate[i]
  return m
