"""The paper's curriculum (section 6.1, table 1) as pure JAX.

Three parameters move with the level: kick (riser) height, goal distance and
passenger mass. As in the paper and the authors' table, distance and mass rise
together to their maxima while the kick stays minimal (levels 0 ..
`distance_levels - 1`), then only the kick rises (the remaining levels). At
the top level the riser is drawn from [maximum - jitter, maximum] so the
final policy is not tuned to a single staircase without training on risers
its chair cannot clear (experiments/learnability/README.md); `top_riser_above`
and `top_mass_below` / `top_mass_above` widen that draw past the full
difficulty, for a policy that must keep taller risers and lighter or heavier
passengers (experiments/arrival/).

Two rules (`mode`) decide which level an episode plays:

- "ladder": one level per env (legged_gym's terrain levels). Each env keeps
  its last `window` outcomes; it advances when `promote` of them are
  successes (the paper: 8 of 10) and the window restarts; it drops a level
  when a full window holds at most `demote` successes. An env must live
  through one episode per level before it reaches the top, so the env steps
  to full difficulty grow with the env count (envs x levels x episode steps:
  ~1.3M at 256 envs, ~20M at 4096).
- "frontier": one table of per-level outcomes shared by the whole
  population (`Table`: decayed episode and success counts over the last
  ~`memory` episodes of each level, pooled over every env and device after
  each step, `record`). A level passes when it holds at least
  `min_episodes` episodes with a success rate of at least `promote_rate`,
  and is lost again only below `demote_rate`; the frontier is the lowest
  level not passed. Each reset draws its level (`draw`) from
  `level_probs`: `review_share` spread over the passed levels below the
  frontier, `ahead_share` over the levels above it (so every level keeps
  gathering evidence, and a level the policy can already do passes at
  once), the rest on the frontier; at the top the frontier keeps all but
  the review share. The population passes a level once enough of its
  episodes, from all envs together, succeed: more envs gather that
  evidence sooner, so the env steps to full difficulty do not grow with
  the env count the way the ladder's do (tests/test_curriculum.py,
  experiments/scale/).

Over a mix of staircases (`env.mix`) the frontier rule can keep one row of
the table per staircase (`by_stairs`): each reset draws its staircase
first and then its level from that staircase's row, so a staircase the
policy already climbs reaches its top while a harder one still trains on
its own lower levels, instead of every staircase waiting on the hardest
one's share of a single top level (experiments/stairs/).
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
  c.top_riser_above = 0.0  # m, and up to this above kick_max there
  c.top_mass_below = 0.0  # kg, top-level mass drawn from mass_max - this
  c.top_mass_above = 0.0  # kg, ... to mass_max + this
  c.mode = "ladder"  # "ladder" (per env) or "frontier" (population)
  # The frontier rule (mode="frontier"):
  c.memory = 200  # episodes: the table forgets with this horizon per level
  c.min_episodes = 30  # a level needs this many before it counts as passed
  c.promote_rate = 0.8  # success rate that passes a level (paper: 8/10)
  c.demote_rate = 0.6  # below this a passed level is lost again
  c.review_share = 0.05  # of resets, on the passed levels below
  c.ahead_share = 0.15  # of resets, on the levels above the frontier
  # Over a mix of staircases: one row of the table per staircase, a level
  # drawn from the row of the staircase drawn first (frontier mode only).
  c.by_stairs = False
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
  spreads = ("top_riser_jitter", "top_riser_above", "top_mass_below",
             "top_mass_above")
  for name in spreads:
    if c[name] < 0:
      raise ValueError(f"curriculum.{name}={c[name]} must be >= 0")
  if c.top_mass_below >= c.mass_max:
    raise ValueError(
        f"curriculum.top_mass_below={c.top_mass_below} leaves no passenger:"
        f" keep it below mass_max ({c.mass_max})")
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
  _check_frontier(c)


MODES = ("ladder", "frontier")


def _check_frontier(c) -> None:
  if c.mode not in MODES:
    raise ValueError(
        f"curriculum.mode={c.mode!r}: use one of {', '.join(MODES)}")
  if not 1 <= c.min_episodes <= c.memory:
    raise ValueError(
        f"curriculum.min_episodes={c.min_episodes} must lie in [1, memory"
        f" ({c.memory})]: a level could never pass")
  if not 0 < c.promote_rate <= 1:
    raise ValueError(
        f"curriculum.promote_rate={c.promote_rate} must lie in (0, 1]")
  if not 0 <= c.demote_rate <= c.promote_rate:
    raise ValueError(
        f"curriculum.demote_rate={c.demote_rate} must lie in [0,"
        f" promote_rate ({c.promote_rate})]")
  for share in ("review_share", "ahead_share"):
    if not 0 <= c[share] < 1:
      raise ValueError(f"curriculum.{share}={c[share]} must lie in [0, 1)")
  if c.by_stairs and c.mode != "frontier":
    raise ValueError(
        "curriculum.by_stairs keeps the frontier table per staircase: set"
        " curriculum.mode=frontier, or by_stairs=False")
  if c.review_share + c.ahead_share >= 1:
    raise ValueError(
        f"curriculum.review_share + ahead_share = "
        f"{c.review_share + c.ahead_share:g} leaves the frontier no resets:"
        " keep their sum below 1")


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


def sample_scene(c, level, rng) -> Params:
  """The level's scene, with the top level's riser and mass drawn from their
  spreads around the full difficulty (m, m, kg)."""
  p = params(c, level)
  top = jp.asarray(level) >= num_levels(c) - 1 if c.enabled else True
  riser = p.riser + jax.random.uniform(
      rng, (), minval=-c.top_riser_jitter, maxval=c.top_riser_above)
  mass = p.mass + jax.random.uniform(
      jax.random.fold_in(rng, 1), (), minval=-c.top_mass_below,
      maxval=c.top_mass_above)
  return Params(
      riser=jp.where(top, jp.maximum(riser, 0.0), p.riser),
      distance=p.distance,
      mass=jp.where(top, mass, p.mass),
  )


def max_riser(c) -> float:
  """The tallest riser the curriculum draws (m)."""
  return c.kick_max + c.top_riser_above


# --------------------------------------------------------------------------
# The frontier rule: one table for the whole population
# --------------------------------------------------------------------------


class Table(NamedTuple):
  """Decayed per-level outcome counts pooled over all envs, and which
  levels the population has passed: [levels], or [staircases, levels] for
  a table kept per staircase (`by_stairs`)."""

  episodes: jax.Array  # [(staircases,) levels] float32
  successes: jax.Array  # [(staircases,) levels] float32
  passed: jax.Array  # [(staircases,) levels] float32, 1 = passed


def empty_table(c, rows: int = 0) -> Table:
  """A table with no episodes: [levels], or [rows, levels] if rows > 0."""
  zero = jp.zeros(((rows,) if rows else ()) + (num_levels(c),), jp.float32)
  return Table(zero, zero, zero)


def rows(table: Table) -> int:
  """The staircases a table is kept for (0: one row for all)."""
  return table.episodes.shape[0] if table.episodes.ndim == 2 else 0


def row(table: Table, stairs) -> Table:
  """The levels of staircase `stairs` (the table itself if kept for all)."""
  if not rows(table):
    return table
  return jax.tree_util.tree_map(lambda x: x[stairs], table)


def pooled(table: Table) -> Table:
  """The per-level counts over all staircases ([levels]); `passed` where
  every staircase passed."""
  if not rows(table):
    return table
  return Table(jp.sum(table.episodes, 0), jp.sum(table.successes, 0),
               jp.min(table.passed, 0))


def counts(c, level, done, success, stairs=None, table_rows=0) -> Table:
  """This step's finished episodes per level (and per staircase `stairs`
  for a table of `table_rows` rows), summed over the leading axes of
  `level`, `done`, `success` (one entry per env); `passed` is zero."""
  hot = jax.nn.one_hot(level, num_levels(c), dtype=jp.float32)
  if table_rows:
    hot = jax.nn.one_hot(stairs, table_rows, dtype=jp.float32)[..., None] * (
        hot[..., None, :])
  lead = jp.ndim(done)
  # An env's outcome over its table entries (levels, or staircases x levels).
  widen = lambda x: jp.asarray(x, jp.float32).reshape(
      jp.shape(x) + (1,) * (hot.ndim - lead))
  d = widen(done) * hot
  s = widen(success) * d
  axes = tuple(range(lead))
  episodes = jp.sum(d, axes)
  return Table(episodes, jp.sum(s, axes), jp.zeros_like(episodes))


def record(c, table: Table, new: Table) -> Table:
  """`table` after `new` episodes: each episode of a level discounts that
  level's earlier ones by (1 - 1/memory), so a level visited steadily holds
  about `memory` episodes, and one visited rarely keeps its old rate. A
  level passes at `promote_rate` and is lost again only below
  `demote_rate`, so the frontier does not flicker at the threshold."""
  decay = (1.0 - 1.0 / c.memory) ** new.episodes
  episodes = table.episodes * decay + new.episodes
  successes = table.successes * decay + new.successes
  enough = episodes >= c.min_episodes
  up = enough & (successes >= c.promote_rate * episodes)
  lost = enough & (successes < c.demote_rate * episodes)
  passed = up | ((table.passed > 0) & ~lost)
  return Table(episodes, successes, passed.astype(jp.float32))


def share(c, tables: Table, level, done, success, axis_name=None,
          stairs=None) -> Table:
  """The level table every env of a batch carries (`tables`, [envs, ...],
  all alike) after the episodes that ended in this step ([envs], on
  staircases `stairs` for a table kept per staircase; over `axis_name`'s
  devices too): one population's outcomes for all resets."""
  old = jax.tree_util.tree_map(lambda x: x[0], tables)
  new = counts(c, level, done, success, stairs, rows(old))
  if axis_name is not None:
    new = jax.lax.psum(new, axis_name)
  table = record(c, old, new)
  return jax.tree_util.tree_map(lambda t, x: jp.broadcast_to(t, x.shape),
                                table, tables)


def success_rate(table: Table) -> jax.Array:
  """Per-level success rate (NaN where a level has no episodes yet)."""
  return jp.where(table.episodes > 0,
                  table.successes / jp.maximum(table.episodes, 1e-6),
                  jp.nan)


def frontier(c, table: Table) -> jax.Array:
  """The lowest level not passed (the top once every level is); per
  staircase for a table kept per staircase ([staircases])."""
  ok = table.passed > 0
  return jp.where(jp.all(ok, -1), num_levels(c) - 1,
                  jp.argmin(ok, -1)).astype(jp.int32)


def level_probs(c, table: Table) -> jax.Array:
  """[levels] probabilities of a reset's level (see the module docstring)
  from one row of the table."""
  n = num_levels(c)
  f = frontier(c, table)
  idx = jp.arange(n)
  below, above = idx < f, idx > f
  n_below, n_above = jp.sum(below), jp.sum(above)
  review = jp.where(n_below > 0, c.review_share, 0.0)
  ahead = jp.where(n_above > 0, c.ahead_share, 0.0)
  return (jp.where(below, review / jp.maximum(n_below, 1), 0.0)
          + jp.where(above, ahead / jp.maximum(n_above, 1), 0.0)
          + jp.where(idx == f, 1.0 - review - ahead, 0.0))


def draw(c, table: Table, rng, stairs=None) -> jax.Array:
  """A reset's level under the frontier rule (int32), from the row of
  staircase `stairs` for a table kept per staircase."""
  return jax.random.choice(
      rng, num_levels(c),
      p=level_probs(c, row(table, stairs))).astype(jp.int32)


class State(NamedTuple):
  level: jax.Array  # int32
  history: jax.Array  # int32 bit field, bit i = outcome i episodes ago
  count: jax.Array  # int32 episodes in the window since the last change


def init(c, rng) -> State:
  """A new env's state: a level in [0, init_max_level] (ladder), or one
  drawn from an empty table (frontier: mostly level 0)."""
  if c.enabled and c.mode == "frontier":
    level = draw(c, empty_table(c), rng)
  else:
    level = jax.random.randint(rng, (), 0, c.init_max_level + 1)
  zero = jp.zeros((), jp.int32)
  return State(level.astype(jp.int32), zero, zero)


def advance(c, state: State, table: Table, done, success, rng,
            counted=True, stairs=None) -> State:
  """The state for the next episode where `done`: the ladder's move (on the
  outcomes `counted`: a staggered episode's cut is not one), or a level
  drawn from the shared table (from the row of the next episode's
  staircase `stairs` where it is kept per staircase)."""
  if not c.enabled or c.mode != "frontier":
    return update(c, state, done & counted, success)
  level = draw(c, table, rng, stairs)
  return state._replace(level=jp.where(done, level,
                                       state.level).astype(jp.int32))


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

