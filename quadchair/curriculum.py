"""The paper's curriculum (section 6.1, table 1) as pure JAX, one level per env.

Three parameters move with the level: kick (riser) height, goal distance and
passenger mass. As in the paper and the authors' table, distance and mass rise
together to their maxima while the kick stays minimal (levels 0 ..
`distance_levels - 1`), then only the kick rises (the remaining levels).

Levels are per environment (legged_gym's terrain levels), not one global
level as in the authors' code: with thousands of parallel robots a global
"8 of the last 10 episodes" rule would be decided by whichever envs finish
first, while per-env levels keep the batch spread over the difficulties the
policy is learning, need no communication between envs or devices, and stay
inside the jitted env step. Each env keeps its last `window` outcomes; it
advances when `promote` of them are successes (the paper: 8 of 10) and the
window restarts; it drops a level when a full window holds at most `demote`
successes. At the top level the riser is drawn from [maximum - jitter,
maximum] so the final policy is not tuned to a single staircase without
training on risers its chair cannot clear (experiments/learnability.md).
"""

from typing import NamedTuple

import jax
import jax.numpy as jp
import ml_collections


def default_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.enabled = True
  c.distance_levels = 8  # levels over which distance and mass rise
  c.kick_levels = 12  # levels over which the riser then rises
  c.kick_min = 0.0001  # m (table 1: 0.01 cm)
  c.kick_max = 0.12  # m (table 1: 12 cm)
  c.distance_min = 0.1  # m
  c.distance_max = 7.0  # m
  c.mass_min = 10.0  # kg
  c.mass_max = 57.0  # kg
  c.window = 4  # episodes remembered per env
  c.promote = 3  # successes in the window to advance (paper: 8 of 10)
  c.demote = 0  # at most this many successes in a full window: step back
  c.init_max_level = 0  # initial levels drawn uniformly in [0, this]
  c.top_riser_jitter = 0.02  # m, drawn below kick_max at the top level
  return c


def check(c) -> None:
  """Raises ValueError with a one-line fix for an impossible curriculum."""
  for lo, hi in (
      ("kick_min", "kick_max"),
      ("distance_min", "distance_max"),
      ("mass_min", "mass_max"),
  ):
    if getattr(c, lo) > getattr(c, hi):
      raise ValueError(
          f"curriculum range inverted: {lo}={getattr(c, lo)} >"
          f" {hi}={getattr(c, hi)}; swap them"
      )
  if c.kick_min < 0 or c.distance_min <= 0 or c.mass_min <= 0:
    raise ValueError(
        "curriculum minima must be positive (kick_min may be 0)"
    )
  if c.distance_levels < 1 or c.kick_levels < 0:
    raise ValueError(
        "curriculum needs distance_levels >= 1 and kick_levels >= 0"
    )
  if not 1 <= c.promote <= c.window or not 0 <= c.demote < c.promote:
    raise ValueError(
        f"curriculum rule needs 1 <= promote ({c.promote}) <= window"
        f" ({c.window}) and 0 <= demote ({c.demote}) < promote"
    )
  if c.window > 30:
    raise ValueError(f"curriculum.window={c.window}: at most 30 episodes")
  if not 0 <= c.init_max_level < num_levels(c):
    raise ValueError(
        f"curriculum.init_max_level={c.init_max_level} must lie in [0,"
        f" {num_levels(c) - 1}]"
    )


def num_levels(c) -> int:
  return c.distance_levels + c.kick_levels


class Params(NamedTuple):
  """The scene of one level: riser (m), goal distance (m), mass (kg)."""

  riser: jax.Array
  distance: jax.Array
  mass: jax.Array


def params(c, level) -> Params:
  """Level -> scene parameters; without curriculum, the full difficulty."""
  if not c.enabled:
    one = jp.ones_like(jp.asarray(level, jp.float32))
    return Params(one * c.kick_max, one * c.distance_max, one * c.mass_max)
  level = jp.asarray(level, jp.float32)
  nd = c.distance_levels
  f_dist = jp.clip(level / max(nd - 1, 1), 0.0, 1.0) if nd > 1 else 1.0
  f_kick = (
      jp.clip((level - (nd - 1)) / c.kick_levels, 0.0, 1.0)
      if c.kick_levels
      else 0.0
  )
  lerp = lambda lo, hi, f: lo + (hi - lo) * f
  return Params(
      riser=lerp(c.kick_min, c.kick_max, f_kick) * jp.ones_like(level),
      distance=lerp(c.distance_min, c.distance_max, f_dist)
      * jp.ones_like(level),
      mass=lerp(c.mass_min, c.mass_max, f_dist) * jp.ones_like(level),
  )


def goal_index(c, level) -> jax.Array:
  """Index of the goal (distance) of a level among `goal_distances`."""
  if not c.enabled:
    return jp.zeros_like(jp.asarray(level, jp.int32))
  return jp.minimum(jp.asarray(level, jp.int32), c.distance_levels - 1)


def goal_distances(c) -> list[float]:
  """Distinct goal distances (m), indexed by `goal_index`."""
  if not c.enabled:
    return [c.distance_max]
  return [
      float(params(c, level).distance) for level in range(c.distance_levels)
  ]


def sample_riser(c, level, rng) -> jax.Array:
  """The level's riser, jittered downwards at the top level (m)."""
  p = params(c, level)
  top = jp.asarray(level) >= num_levels(c) - 1 if c.enabled else True
  jitter = jax.random.uniform(rng, (), minval=-c.top_riser_jitter,
                              maxval=0.0)
  return jp.where(top, jp.maximum(p.riser + jitter, 0.0), p.riser)


class State(NamedTuple):
  level: jax.Array  # int32
  history: jax.Array  # int32 bit field, bit i = outcome i episodes ago
  count: jax.Array  # int32 episodes in the window since the last change


def init(c, rng) -> State:
  level = jax.random.randint(rng, (), 0, c.init_max_level + 1)
  zero = jp.zeros((), jp.int32)
  return State(level.astype(jp.int32), zero, zero)


def update(c, state: State, done, success) -> State:
  """Records an episode outcome where `done`, and moves the level."""
  if not c.enabled:
    return state
  history = ((state.history << 1) | success.astype(jp.int32)) & (
      (1 << c.window) - 1
  )
  count = jp.minimum(state.count + 1, c.window)
  wins = jax.lax.population_count(history)
  up = success & (wins >= c.promote)
  down = (count >= c.window) & (wins <= c.demote)
  top = num_levels(c) - 1
  level = jp.clip(state.level + up.astype(jp.int32) - down.astype(jp.int32),
                  0, top)
  moved = up | down
  new = State(
      level=level.astype(jp.int32),
      history=jp.where(moved, 0, history).astype(jp.int32),
      count=jp.where(moved, 0, count).astype(jp.int32),
  )
  return jax.tree_util.tree_map(lambda n, o: jp.where(done, n, o), new, state)
