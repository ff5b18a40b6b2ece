"""The MJX stair environment (issue 4). One small env, compiled once."""

import math

import jax
import jax.numpy as jp
from mujoco import mjx
import numpy as np
import pytest

from quadchair import arrival
from quadchair import chair
from quadchair import curriculum
from quadchair import env as env_lib
from quadchair import rewards
from quadchair import scene
from quadchair import sensors
from quadchair import stairs

B = 4


def small_config(task="ascent"):
  c = env_lib.default_config(task)
  c.backend = "mjx"  # this file tests the MJX env; test_physics the C one
  c.lidar.num_azimuth = 4
  c.lidar.layers_deg = (0.0, 30.0)
  c.episode_length_s = 2.0
  return c


@pytest.fixture(scope="module")
def env():
  return env_lib.StairEnv(small_config())


@pytest.fixture(scope="module")
def fns(env):
  return {
      "reset": jax.jit(jax.vmap(env.reset)),
      "step": jax.jit(jax.vmap(env.step)),
      "episode": jax.jit(env._reset_episode),  # pylint: disable=protected-access
      "judge": jax.jit(
          lambda info, data: env.judge.outcome(
              info, env.physics.readings(data), jp.zeros(env.action_size), data  # pylint: disable=protected-access
          )
      ),
      "readings": jax.jit(env.physics.readings),
  }


@pytest.fixture(scope="module")
def rollout(env, fns):
  """200 steps of random actions for B envs; returns the states seen."""
  state = fns["reset"](jax.random.split(jax.random.PRNGKey(0), B))
  first = state
  key = jax.random.PRNGKey(1)
  rewards_seen, obs_ok, diverged, ended = [], True, 0.0, 0.0
  for _ in range(200):
    key, k = jax.random.split(key)
    action = jax.random.uniform(k, (B, env.action_size), minval=-1, maxval=1)
    state = fns["step"](state, action)
    rewards_seen.append(np.asarray(state.reward))
    diverged += float(np.sum(state.metrics["episode/diverged"]))
    ended += float(np.sum(state.done))
    obs_ok &= all(
        bool(np.all(np.isfinite(np.asarray(o))))
        for o in jax.tree_util.tree_leaves(state.obs)
    )
  assert ended > 0  # random actions end episodes: the counts below mean much
  return first, state, np.array(rewards_seen), obs_ok, diverged


def test_shapes_and_dtypes_are_stable(env, rollout):
  first, last, _, _, _ = rollout
  sizes = env.observation_size
  assert first.obs["state"].shape == (B,) + sizes["state"]
  assert first.obs["privileged_state"].shape == (B,) + sizes["privileged_state"]
  leaves0 = jax.tree_util.tree_leaves(first)
  leaves1 = jax.tree_util.tree_leaves(last)
  assert jax.tree_util.tree_structure(first) == jax.tree_util.tree_structure(
      last
  )
  for a, b in zip(leaves0, leaves1):
    assert a.shape == b.shape and a.dtype == b.dtype
  assert last.reward.dtype == jp.float32 and last.done.shape == (B,)


def test_200_random_steps_no_nan(rollout):
  _, last, rewards_seen, obs_ok, diverged = rollout
  assert obs_ok and np.all(np.isfinite(rewards_seen))
  assert np.all(np.isfinite(np.asarray(last.pipeline_state.qpos)))
  assert diverged == 0  # no episode ended because the physics blew up


def test_paper_reward_terms_by_hand():
  c = rewards.default_config("paper")
  nav = jp.array([1.0, 0.0])
  # 0.3 m/s along the path, 0.4 m/s across, heading error 0.5 rad while
  # turning towards it at 0.8 rad/s, pitching at 0.2 rad/s.
  terms = rewards.paper_terms(
      c, jp.array([0.3, 0.4, 0.0]), jp.array([0.0, 0.2, 0.8]), nav,
      0.5, jp.array(False), jp.array(False)
  )
  assert float(terms["lin_vel"]) == pytest.approx(math.exp(-2 * 0.3**2))
  assert float(terms["ang_vel"]) == pytest.approx(
      math.exp(-1.5 * (0.8 * 0.5 - 0.6) ** 2)
  )
  assert float(terms["base_motion"]) == pytest.approx(
      math.exp(-1.5 * 0.4**2) + math.exp(-1.5 * 0.2**2)
  )
  assert float(terms["goal"]) == 0 and float(terms["fall"]) == 0
  fast = rewards.paper_terms(
      c, jp.array([0.9, 0.0, 0.0]), jp.zeros(3), nav, 0.0, jp.array(True),
      jp.array(True)
  )
  assert float(fast["lin_vel"]) == 1.0
  assert float(fast["goal"]) == 10000 and float(fast["fall"]) == -1000
  # Dense terms count per 0.1 s decision: at 50 Hz each gets 0.2.
  total, scaled = rewards.combine(c, terms, rewards.shaping_terms(
      0.0, 0.0, 0.0, jp.zeros(2), jp.zeros(2), jp.zeros((4, 3)),
      jp.zeros(4, bool), 0.0, False, 0.0), 0.02)
  assert float(scaled["lin_vel"]) == pytest.approx(0.2 * float(terms["lin_vel"]))
  assert float(total) == pytest.approx(
      0.2 * sum(float(terms[k]) for k in ("lin_vel", "ang_vel", "base_motion"))
  )


def _one(tree, i=0):
  return jax.tree_util.tree_map(lambda x: x[i], tree)


@pytest.fixture(scope="module")
def far(env, fns):
  """(info, data) of an episode whose goal is 7 m away (not yet reached)."""
  level = env.config.curriculum.distance_levels - 1
  cur = curriculum.State(jp.int32(level), jp.int32(0), jp.int32(0))
  data, info, _ = fns["episode"](jax.random.PRNGKey(7), cur)
  return info, data


def _kinematics(env, data):
  return mjx.kinematics(env.physics.model, data)


def test_fall_goal_and_timeout_terminate(env, fns, far):
  info, data = far
  out = fns["judge"](info, data)
  assert not bool(out["done"])
  # Tilted 60 deg about x: a fall, with the paper's penalty.
  q = data.qpos.at[3:7].set(
      jp.array([math.cos(math.pi / 6), math.sin(math.pi / 6), 0.0, 0.0])
  )
  out = fns["judge"](info, _kinematics(env, data.replace(qpos=q)))
  assert bool(out["fell"]) and bool(out["done"]) and not bool(out["success"])
  assert float(out["terms"]["fall"]) == -1000
  # Trunk centre inside the goal box, at rest: success only once it has
  # stood there for arrival.hold_s, then +10000.
  goal = info["goal_center"]
  q = data.qpos.at[0:2].set(goal + 0.1)
  inside = _kinematics(env, data.replace(qpos=q, qvel=data.qvel * 0))
  out = fns["judge"](info, inside)
  assert bool(out["in_goal"]) and int(out["held"]) == 1
  assert not bool(out["success"]) and not bool(out["done"])
  assert float(out["terms"]["goal"]) == 0
  need = arrival.hold_steps(env.config.arrival, env.config.ctrl_dt)
  standing = {**info, "held": jp.int32(need - 1)}
  out = fns["judge"](standing, inside)
  assert bool(out["success"]) and bool(out["done"])
  assert float(out["terms"]["goal"]) == 10000
  # Moving through it at 0.5 m/s: the count starts again, no success.
  moving = inside.replace(qvel=inside.qvel.at[0].set(0.5))
  out = fns["judge"](standing, moving)
  assert int(out["held"]) == 0 and not bool(out["success"])
  # Time limit: done, flagged as time-out (truncation), not a failure.
  late = {**info, "step": jp.int32(env.episode_steps)}
  out = fns["judge"](late, data)
  assert bool(out["timeout"]) and bool(out["done"]) and not bool(out["fell"])


def test_timeout_sets_truncation_in_step(env, fns, far, rollout):
  first, _, _, _, _ = rollout
  info, data = far
  batch = lambda x: jp.broadcast_to(x, (B,) + jp.shape(x))
  info = {**info, "step": jp.int32(env.episode_steps - 1)}
  state = first.replace(
      pipeline_state=jax.tree_util.tree_map(batch, data),
      info=jax.tree_util.tree_map(batch, info),
  )
  out = fns["step"](state, jp.zeros((B, env.action_size)))
  done = np.asarray(out.done) > 0
  trunc = np.asarray(out.info["truncation"]) > 0
  assert np.all(done)
  assert np.all(trunc | (np.asarray(out.metrics["episode/fall"]) > 0))
  assert np.all(np.asarray(out.info["step"]) == 0)  # auto-reset happened


def test_touching_stairs_is_a_fall(env, fns, far):
  info, data = far
  q = data.qpos.at[2].set(0.05)  # trunk dropped onto the floor
  out = fns["judge"](info, _kinematics(env, data.replace(qpos=q)))
  assert bool(out["touched"]) and bool(out["fell"])


def test_curriculum_moves_and_scene_follows(env, fns):
  c = env.config.curriculum
  state = curriculum.State(jp.int32(0), jp.int32(0), jp.int32(0))
  for _ in range(c.promote):
    state = curriculum.update(c, state, jp.array(True), jp.array(True))
  assert int(state.level) == 1 and int(state.count) == 0
  for _ in range(c.window):
    state = curriculum.update(c, state, jp.array(True), jp.array(False))
  assert int(state.level) == 0  # a window without success steps back
  untouched = curriculum.update(c, state, jp.array(False), jp.array(True))
  assert int(untouched.count) == int(state.count)

  top = curriculum.num_levels(c) - 1
  for level in (0, c.distance_levels - 1, top):
    cur = curriculum.State(jp.int32(level), jp.int32(0), jp.int32(0))
    data, info, _ = fns["episode"](jax.random.PRNGKey(level), cur)
    p = curriculum.params(c, level)
    assert float(info["mass"]) == pytest.approx(float(p.mass))
    riser = float(info["riser"])
    if level < top:
      assert riser == pytest.approx(float(p.riser), abs=1e-7)
    else:
      # Jittered downwards only: never above the maximum.
      assert c.kick_max - c.top_riser_jitter - 1e-6 <= riser
      assert riser <= c.kick_max + 1e-6
    # The simulated boxes have their tops at level * riser, or below the
    # floor where that is lower than a real step ...
    for k, box in enumerate(env.arena.built.solid_boxes):
      mocap = int(env.ids.box_mocap[k])
      top_z = float(data.mocap_pos[mocap][2]) + box.half_size[2]
      want = box.level * riser
      want = stairs.SUNK_TOP if want < stairs.MIN_STEP else want
      assert top_z == pytest.approx(want, abs=1e-5)
    # ... the goal sits at the level's distance from the nominal start ...
    start = env.arena.built.start("ascent")
    assert float(info["goal_center"][0]) - start.x == pytest.approx(
        float(p.distance), abs=1e-4
    )
    # ... and the model stepped for this env carries the passenger mass.
    model = env.physics.model_for(info["mass"])
    assert float(model.body_mass[env.ids.passenger]) == pytest.approx(
        float(p.mass)
    )


def _ray_box(origin, d, lo, hi):
  with np.errstate(divide="ignore", invalid="ignore"):
    t1, t2 = (lo - origin) / d, (hi - origin) / d
  tmin = np.nanmax(np.minimum(t1, t2))
  tmax = np.nanmin(np.maximum(t1, t2))
  return tmin if tmax >= max(tmin, 0) else np.inf


def test_lidar_matches_analytic_distances(env, fns):
  top = curriculum.num_levels(env.config.curriculum) - 1
  cur = curriculum.State(jp.int32(top), jp.int32(0), jp.int32(0))
  data, info, _ = fns["episode"](jax.random.PRNGKey(5), cur)
  # Put the robot 0.6 m before the first riser, level, facing the stairs.
  q = data.qpos.at[0:3].set(jp.array([-0.6, 0.0, 0.5])).at[3:7].set(
      jp.array([1.0, 0.0, 0.0, 0.0])
  )
  data = _kinematics(env, data.replace(qpos=q))
  got = np.asarray(fns["readings"](data).lidar)
  cfg = env.config.lidar
  dirs = sensors.lidar_directions(cfg)  # trunk frame == world (identity)
  origins = np.asarray(data.site_xpos[np.asarray(env.ids.lidar_sites)])
  riser = float(info["riser"])
  centers = np.asarray(scene.box_centers(env.arena.built, riser))
  boxes = [
      (c - np.array(b.half_size), c + np.array(b.half_size))
      for c, b in zip(centers, env.arena.built.solid_boxes)
  ]
  for c, b in zip(env.arena.built.wall_boxes, env.arena.built.wall_boxes):
    cc = np.array(b.center(env.arena.built.spec.riser))
    boxes.append((cc - np.array(b.half_size), cc + np.array(b.half_size)))
  want = []
  for s in range(2):
    for d in dirs[s]:
      t = min([_ray_box(origins[s], d, lo, hi) for lo, hi in boxes])
      if d[2] < 0:
        t = min(t, origins[s][2] / -d[2])
      want.append(min(t, cfg.max_range))
  np.testing.assert_allclose(got, np.array(want), atol=2e-3)
  assert riser > 0.09  # real steps in view, not a flat floor
  assert np.any(np.array(want) < cfg.max_range)


def test_observation_is_that_of_the_data_each_env_keeps(env, fns):
  """The step casts the rays once, on the stepped or the reset data: its
  observation equals the one finish_step (or the reset) would give."""

  def expected(prev_info, out):
    data, done = out.pipeline_state, out.done > 0
    r = env.physics.readings(data)
    r = jax.tree_util.tree_map(
        lambda a, b: jp.where(done, a, b),
        r._replace(toe_force=jp.zeros((4, 3))), r)
    seen = {**out.info, "prev_lin_vel": jp.where(
        done, out.info["prev_lin_vel"], prev_info["prev_lin_vel"])}
    return env.observe(seen, r)

  want = jax.jit(jax.vmap(expected))
  state = fns["reset"](jax.random.split(jax.random.PRNGKey(3), B))
  key, resets = jax.random.PRNGKey(4), 0
  for _ in range(110):  # 2 s episodes: every env resets once at least
    key, k = jax.random.split(key)
    action = jax.random.uniform(k, (B, env.action_size), minval=-1, maxval=1)
    out = fns["step"](state, action)
    ref = want(state.info, out)
    for name in ("state", "privileged_state"):
      np.testing.assert_allclose(np.asarray(out.obs[name]),
                                 np.asarray(ref[name]), rtol=1e-6, atol=1e-6)
    resets += int(np.sum(out.done))
    state = out
  assert resets >= B


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("task", "sideways", "unknown task"),
        ("curriculum.kick_min", 0.5, "range inverted"),
        ("lidar.num_azimuth", 0, "zero rays"),
        ("ctrl_dt", 0.003, "tg_dt <= ctrl_dt"),
    ],
)
def test_bad_config_fails_at_construction(field, value, message):
  c = small_config()
  *parents, leaf = field.split(".")
  node = c
  for p in parents:
    node = node[p]
  node[leaf] = value
  with pytest.raises(ValueError, match=message):
    env_lib.StairEnv(c)


def test_foot_residuals_are_low_passed(env, fns):
  """Each TG update moves the applied residuals 1 - exp(-tg_dt / tau) of the
  way to the action's; tau = 0 applies them at once."""
  state = fns["reset"](jax.random.split(jax.random.PRNGKey(3), B))
  info = jax.tree_util.tree_map(lambda x: x[0], state.info)
  action = jp.zeros(env.action_size).at[:12].set(1.0)
  control = jax.jit(env.control)
  at_rest = chair.Feedback.at_rest(0.0)  # the chair's readings
  c = env.config
  alpha = 1.0 - math.exp(-c.tg_dt / c.residual_filter_s)
  full = c.gait.residual_scale
  for k in range(1, 4):
    _, updates = control(info, jp.zeros(3), jp.eye(3), action, at_rest)
    info = {**info, **updates, "tg_step": info["tg_step"] + 1}
    np.testing.assert_allclose(np.asarray(info["residuals"]),
                               full * (1.0 - (1.0 - alpha) ** k), rtol=1e-5)
  c0 = small_config()
  c0.residual_filter_s = 0.0
  unfiltered = env_lib.StairEnv(c0)
  _, updates = jax.jit(unfiltered.control)(
      {**info, "residuals": jp.zeros((4, 3))}, jp.zeros(3), jp.eye(3), action,
      at_rest)
  np.testing.assert_allclose(np.asarray(updates["residuals"]), full)


def test_mjx_nan_ends_only_that_episode_as_diverged(env, fns, rollout):
  first, _, _, _, _ = rollout
  qvel = first.pipeline_state.qvel.at[2, 1].set(jp.nan)
  state = first.replace(pipeline_state=first.pipeline_state.replace(qvel=qvel))
  out = fns["step"](state, jp.zeros((B, env.action_size)))
  diverged = np.asarray(out.metrics["episode/diverged"])
  assert diverged[2] == 1.0 and np.sum(diverged) == 1.0
  c = env.config.reward
  assert float(out.reward[2]) == c.scales.fall * c.fall
  assert np.all(np.isfinite(np.asarray(out.pipeline_state.qpos)))


def test_share_curriculum_pools_the_batch_into_every_env(env, fns):
  """The episodes that end in one step, over all envs of the batch, land
  in the level table each env carries (the trainer's pooling step)."""
  state = fns["reset"](jax.random.split(jax.random.PRNGKey(3), B))
  n = curriculum.num_levels(env.config.curriculum)
  level = jp.array([0, 2, 2, n - 1], jp.float32)
  done = jp.array([1.0, 1.0, 0.0, 1.0])
  success = jp.array([1.0, 0.0, 1.0, 1.0])
  metrics = {**state.metrics, "episode/level": level * done,
             "episode/success": success * done}
  shared = env.share_curriculum(state.replace(done=done, metrics=metrics))
  table = shared.info["cur_table"]
  want = np.zeros(n)
  want[[0, 2, n - 1]] = 1.0
  for i in range(B):  # the same table in every env
    np.testing.assert_array_equal(table.episodes[i], want)
    np.testing.assert_array_equal(
        np.asarray(table.successes[i])[[0, 2, n - 1]], [1.0, 0.0, 1.0])
  # Pooled again with nothing ending: the counts stay.
  again = env.share_curriculum(shared.replace(done=0 * done))
  np.testing.assert_array_equal(again.info["cur_table"].episodes,
                                table.episodes)


def test_a_staggered_episode_ends_early_and_is_not_counted(env, fns, far,
                                                           rollout):
  """`stagger` draws each env's first time limit from (0, full]; the
  time-out at such a limit is flagged `cut` and stays out of the level
  table, while one at the full limit counts as the failure it is."""
  first, _, _, _, _ = rollout
  keys = jax.random.split(jax.random.PRNGKey(5), 64)
  one = jax.tree_util.tree_map(lambda x: x[0], first)
  limits = np.asarray(jax.vmap(lambda k: env.stagger(one, k).info["limit"])(
      keys))
  assert limits.min() >= 1 and limits.max() <= env.episode_steps
  assert len(set(limits.tolist())) > 10  # spread, not one value
  info, data = far
  batch = lambda x: jp.broadcast_to(x, (B,) + jp.shape(x))
  # Envs 0-1 at the last decision of a 3-decision (staggered) episode, 2-3
  # at the last of a full one.
  limit = jp.array([3, 3, env.episode_steps, env.episode_steps], jp.int32)
  infos = jax.tree_util.tree_map(batch, info)
  infos = {**infos, "limit": limit, "step": limit - 1}
  state = first.replace(pipeline_state=jax.tree_util.tree_map(batch, data),
                        info=infos)
  out = fns["step"](state, jp.zeros((B, env.action_size)))
  timed_out = np.asarray(out.info["time_out"]) > 0
  assert np.all(timed_out)  # standing still 7 m away: no success, no fall
  np.testing.assert_array_equal(np.asarray(out.info["cut"]), [1, 1, 0, 0])
  # The reset episodes run to the full limit again.
  assert np.all(np.asarray(out.info["limit"]) == env.episode_steps)
  table = env.share_curriculum(out).info["cur_table"]
  level = int(info["level"])
  np.testing.assert_allclose(np.asarray(table.episodes[0])[level], 2.0)
