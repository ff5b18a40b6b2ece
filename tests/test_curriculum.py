"""The frontier curriculum: one level table for the whole population."""

import jax
import jax.numpy as jp
import ml_collections
import numpy as np
import pytest

from quadchair import curriculum


def frontier_config(**changes) -> ml_collections.ConfigDict:
  c = curriculum.default_config()
  c.distance_levels, c.kick_levels = 4, 6  # the presets' 10 levels
  c.mode = "frontier"
  c.update(changes)
  return c


def table_of(episodes, successes, c=None) -> curriculum.Table:
  """A table of these counts, each level passed as `record` would pass it
  from scratch (where `c` is given)."""
  episodes = np.asarray(episodes, np.float32)
  successes = np.asarray(successes, np.float32)
  passed = np.zeros_like(episodes)
  if c is not None:
    passed = ((episodes >= c.min_episodes)
              & (successes >= c.promote_rate * episodes)).astype(np.float32)
  return curriculum.Table(jp.asarray(episodes), jp.asarray(successes),
                          jp.asarray(passed))


def test_an_empty_table_puts_the_population_on_level_zero():
  c = frontier_config()
  p = np.asarray(curriculum.level_probs(c, curriculum.empty_table(c)))
  assert p.sum() == pytest.approx(1.0)
  assert p[0] == pytest.approx(1.0 - c.ahead_share)
  # Every harder level keeps gathering evidence, evenly.
  np.testing.assert_allclose(p[1:], c.ahead_share / 9, rtol=1e-6)


def test_passed_levels_move_the_frontier_and_keep_a_review_share():
  c = frontier_config()
  n = curriculum.num_levels(c)
  episodes = np.zeros(n)
  successes = np.zeros(n)
  episodes[:3], successes[:3] = 50, 45  # 0.9 >= promote_rate
  episodes[3], successes[3] = 50, 30  # 0.6: not passed
  episodes[5], successes[5] = 50, 50  # passed, but above the frontier
  t = table_of(episodes, successes, c)
  assert int(curriculum.frontier(c, t)) == 3
  p = np.asarray(curriculum.level_probs(c, t))
  np.testing.assert_allclose(p[:3], c.review_share / 3, rtol=1e-6)
  assert p[3] == pytest.approx(1 - c.review_share - c.ahead_share)
  np.testing.assert_allclose(p[4:], c.ahead_share / 6, rtol=1e-6)
  # Too few episodes do not pass a level, whatever their rate.
  episodes[3], successes[3] = c.min_episodes - 1, c.min_episodes - 1
  t = table_of(episodes, successes, c)
  assert int(curriculum.frontier(c, t)) == 3


def test_at_the_top_all_but_the_review_share_plays_the_full_stair():
  c = frontier_config()
  n = curriculum.num_levels(c)
  t = table_of(np.full(n, 100.0), np.full(n, 95.0), c)
  assert int(curriculum.frontier(c, t)) == n - 1
  p = np.asarray(curriculum.level_probs(c, t))
  assert p[-1] == pytest.approx(1 - c.review_share)
  assert p.sum() == pytest.approx(1.0)


def test_counts_pool_a_batch_of_envs_per_level():
  c = frontier_config()
  level = jp.array([[0, 0, 3], [3, 9, 9]])  # two devices x three envs
  done = jp.array([[True, True, False], [True, True, True]])
  success = jp.array([[True, False, True], [False, True, True]])
  new = curriculum.counts(c, level, done, success)
  want_episodes = np.zeros(10)
  want_episodes[[0, 3, 9]] = [2, 1, 2]
  want_successes = np.zeros(10)
  want_successes[[0, 9]] = [1, 2]
  np.testing.assert_array_equal(new.episodes, want_episodes)
  np.testing.assert_array_equal(new.successes, want_successes)


def test_the_table_remembers_about_memory_episodes_per_level():
  c = frontier_config(memory=50)
  t = curriculum.empty_table(c)
  record = jax.jit(lambda t, k, s: curriculum.record(
      c, t, curriculum.Table(k, s, 0 * k)))
  k = np.zeros(10)
  k[2] = 4.0
  for _ in range(200):  # 800 failures at level 2, then 800 successes
    t = record(t, k, 0 * k)
  assert float(t.episodes[2]) == pytest.approx(50, rel=0.05)
  for _ in range(200):
    t = record(t, k, k)
  assert float(curriculum.success_rate(t)[2]) > 0.99  # the old ones forgotten
  assert float(t.episodes[0]) == 0.0  # levels without episodes untouched
  assert np.isnan(float(curriculum.success_rate(t)[0]))


def test_a_passed_level_is_lost_only_below_the_demote_rate():
  c = frontier_config(memory=50, promote_rate=0.8, demote_rate=0.6)
  record = jax.jit(lambda t, k, s: curriculum.record(
      c, t, curriculum.Table(k, s, 0 * k)))
  k = np.zeros(10)
  k[0] = 10.0
  t = curriculum.empty_table(c)
  passed = []
  # 0.9, then 0.7 (between the two rates), then 0.3 success at level 0.
  for rate in [0.9] * 20 + [0.7] * 40 + [0.3] * 40:
    t = record(t, k, rate * k)
    passed.append(float(t.passed[0]))
  assert passed[19] == 1.0  # passed at 0.9
  assert all(passed[20:60])  # kept at 0.7, under promote_rate
  assert passed[-1] == 0.0  # lost at 0.3
  t = curriculum.empty_table(c)
  for _ in range(40):
    t = record(t, k, 0.7 * k)  # 0.7 from scratch never passes
  assert float(t.passed[0]) == 0.0


def test_draws_follow_the_level_probabilities():
  c = frontier_config()
  t = table_of(np.r_[np.full(4, 100.0), np.zeros(6)],
               np.r_[np.full(4, 100.0), np.zeros(6)], c)
  keys = jax.random.split(jax.random.PRNGKey(0), 20000)
  levels = np.asarray(jax.vmap(lambda k: curriculum.draw(c, t, k))(keys))
  freq = np.bincount(levels, minlength=10) / len(levels)
  np.testing.assert_allclose(freq, curriculum.level_probs(c, t), atol=0.01)


def _population(c, n_envs, episode_steps, steps, success_fn):
  """Top-level share after each of `steps` decisions of `n_envs` envs whose
  episodes last `episode_steps` and succeed with `success_fn(level)`: the
  env's own curriculum functions (init, advance, counts, record)."""

  def step(carry, key):
    cur, table, left = carry
    left = left - 1
    done = left <= 0
    ok = success_fn(cur.level)
    new = curriculum.counts(c, cur.level, done, ok)
    keys = jax.random.split(key, n_envs)
    cur = jax.vmap(lambda s, d, o, k: curriculum.advance(c, s, table, d, o,
                                                         k))(cur, done, ok,
                                                             keys)
    table = curriculum.record(c, table, new)
    left = jp.where(done, episode_steps, left)
    top = jp.mean(cur.level == curriculum.num_levels(c) - 1)
    return (cur, table, left), top

  @jax.jit
  def run(key):
    k_init, k_steps = jax.random.split(key)
    cur = jax.vmap(lambda k: curriculum.init(c, k))(
        jax.random.split(k_init, n_envs))
    left = jp.full((n_envs,), episode_steps)
    _, top = jax.lax.scan(step, (cur, curriculum.empty_table(c), left),
                          jax.random.split(k_steps, steps))
    return top

  return np.asarray(run(jax.random.PRNGKey(1)))


def _rounds_to_top(c, n_envs, episode_steps=20, rounds=30):
  top = _population(c, n_envs, episode_steps, rounds * episode_steps,
                    lambda level: jp.ones_like(level, bool))
  reached = np.flatnonzero(top >= 0.9)
  return (reached[0] + 1) / episode_steps if reached.size else np.inf


def test_a_capable_population_reaches_the_top_in_rounds_not_levels():
  """With a policy that succeeds everywhere, the per-env ladder needs one
  episode per env per level, so its env steps to the full stair grow with
  the env count; the frontier rule needs a few rounds of episodes, fewer
  the more envs gather the evidence."""
  frontier = frontier_config()
  ladder = frontier_config(mode="ladder", window=2, promote=1, demote=0)
  n_levels = curriculum.num_levels(frontier)
  small, large = 256, 2048
  f_small, f_large = (_rounds_to_top(frontier, n) for n in (small, large))
  l_small, l_large = (_rounds_to_top(ladder, n) for n in (small, large))
  assert l_small >= n_levels - 1 and l_large >= n_levels - 1
  assert f_large <= 4
  # env steps = rounds x envs x episode steps
  assert f_large * large <= 3 * f_small * small
  assert l_large * large >= 7 * l_small * small


def test_the_population_stays_where_the_policy_fails():
  c = frontier_config()
  top = _population(c, 512, 20, 400, lambda level: level < 5)
  # Level 5 never passes: the top keeps its look-ahead share (of 4 levels).
  assert np.mean(top[-200:]) == pytest.approx(c.ahead_share / 4, abs=0.01)


@pytest.mark.parametrize("changes, message", [
    (dict(mode="frontiers"), "curriculum.mode='frontiers'"),
    (dict(review_share=0.5, ahead_share=0.5), "leaves the frontier no"),
    (dict(min_episodes=300), "curriculum.min_episodes=300"),
    (dict(promote_rate=0.0), "curriculum.promote_rate=0.0"),
    (dict(ahead_share=-0.1), "curriculum.ahead_share=-0.1"),
    (dict(demote_rate=0.9), "curriculum.demote_rate=0.9"),
    (dict(top_riser_above=-0.02), "curriculum.top_riser_above=-0.02"),
    (dict(top_mass_below=60.0), "curriculum.top_mass_below=60.0 leaves"),
])
def test_impossible_frontier_settings_are_refused_in_one_line(changes,
                                                              message):
  with pytest.raises(ValueError, match=message) as e:
    curriculum.check(frontier_config(**changes))
  assert "\n" not in str(e.value)


def test_the_top_level_draws_riser_and_mass_from_their_spreads():
  c = frontier_config(top_riser_jitter=0.02, top_riser_above=0.04,
                      top_mass_below=47.0, top_mass_above=23.0)
  top = curriculum.num_levels(c) - 1
  keys = jax.random.split(jax.random.PRNGKey(0), 2000)
  draw = jax.vmap(lambda k, l: curriculum.sample_scene(c, l, k))
  p = draw(keys, jp.full(2000, top))
  riser, mass = np.asarray(p.riser), np.asarray(p.mass)
  assert riser.min() >= c.kick_max - 0.02 - 1e-6
  assert riser.max() <= c.kick_max + 0.04 + 1e-6
  assert np.mean(riser > c.kick_max) == pytest.approx(2 / 3, abs=0.05)
  assert mass.min() >= 10.0 - 1e-4 and mass.max() <= 80.0 + 1e-4
  assert np.std(mass) == pytest.approx(70 / 12 ** 0.5, rel=0.1)
  assert curriculum.max_riser(c) == pytest.approx(c.kick_max + 0.04)
  # Below the top the level's own scene, whatever the spreads.
  below = draw(keys[:10], jp.full(10, top - 1))
  want = curriculum.params(c, top - 1)
  np.testing.assert_allclose(below.riser, want.riser)
  np.testing.assert_allclose(below.mass, want.mass)
  # Without spreads the riser is drawn as before (seeded runs unchanged).
  plain = frontier_config(top_riser_jitter=0.02)
  one = curriculum.sample_scene(plain, top, keys[0])
  old = jp.maximum(curriculum.params(plain, top).riser + jax.random.uniform(
      keys[0], (), minval=-0.02, maxval=0.0), 0.0)
  assert float(one.riser) == float(old)
  assert float(one.mass) == float(curriculum.params(plain, top).mass)


def test_the_ladder_moves_only_on_counted_outcomes():
  """A staggered episode's cut (`counted` False) neither promotes nor
  fills the ladder's window; a counted success does."""
  c = curriculum.default_config()
  c.promote, c.window = 1, 4
  s = curriculum.State(jp.int32(2), jp.int32(0), jp.int32(0))
  key = jax.random.PRNGKey(0)
  table = curriculum.empty_table(c)
  yes = jp.bool_(True)
  skipped = curriculum.advance(c, s, table, yes, yes, key, counted=False)
  assert int(skipped.level) == 2 and int(skipped.count) == 0
  moved = curriculum.advance(c, s, table, yes, yes, key, counted=True)
  assert int(moved.level) == 3


# ---------------------------------------------------------------------------
# A table kept per staircase (`by_stairs`): one row per entry of a mix.
# ---------------------------------------------------------------------------


def test_a_table_per_staircase_counts_each_episode_in_its_own_row():
  c = frontier_config(by_stairs=True)
  table = curriculum.empty_table(c, rows=3)
  assert table.episodes.shape == (3, 10)
  level = jp.array([0, 0, 5, 9, 9])
  stairs = jp.array([0, 2, 2, 1, 1])
  done = jp.array([1.0, 1.0, 1.0, 1.0, 0.0])  # the last goes on
  success = jp.array([1.0, 0.0, 1.0, 1.0, 1.0])
  new = curriculum.counts(c, level, done, success, stairs, table_rows=3)
  want = np.zeros((3, 10))
  want[0, 0] = want[2, 0] = want[2, 5] = want[1, 9] = 1.0
  np.testing.assert_array_equal(new.episodes, want)
  won = np.zeros((3, 10))
  won[0, 0] = won[2, 5] = won[1, 9] = 1.0
  np.testing.assert_array_equal(new.successes, won)
  # `share` pools them into every env's copy of the table.
  tables = jax.tree_util.tree_map(lambda x: jp.broadcast_to(x, (5,) + x.shape),
                                  table)
  shared = curriculum.share(c, tables, level, done, success, stairs=stairs)
  np.testing.assert_array_equal(shared.episodes[4], want)


def test_each_staircase_draws_from_its_own_frontier():
  c = frontier_config(by_stairs=True, review_share=0.0, ahead_share=0.0)
  n = curriculum.num_levels(c)
  # Staircase 0 has passed every level, staircase 1 only the first three.
  episodes = np.full((2, n), 100.0)
  successes = np.stack([np.full(n, 100.0),
                        np.r_[np.full(3, 100.0), np.zeros(n - 3)]])
  t = table_of(episodes, successes, c)
  np.testing.assert_array_equal(curriculum.frontier(c, t), [n - 1, 3])
  keys = jax.random.split(jax.random.PRNGKey(1), 200)
  for stairs, want in ((0, n - 1), (1, 3)):
    levels = jax.vmap(lambda k, s=stairs: curriculum.draw(c, t, k, s))(keys)
    assert set(np.asarray(levels).tolist()) == {want}
  pooled = curriculum.pooled(t)
  np.testing.assert_array_equal(pooled.episodes, np.full(n, 200.0))
  assert float(pooled.passed[n - 1]) == 0.0  # not every staircase passed it


def test_by_stairs_needs_the_frontier_rule():
  c = frontier_config(by_stairs=True, mode="ladder")
  with pytest.raises(ValueError, match="curriculum.mode=frontier"):
    curriculum.check(c)
