"""The staircase mix: one model's slid boxes are each named flight exactly."""

import dataclasses

import jax
import jax.numpy as jp
import ml_collections
import numpy as np
import pytest

from quadchair import scene
from quadchair import stair_mix
from quadchair import stairs

BASE = stairs.scene_spec("straight")
STRAIGHT_FAMILY = ("straight", "steep_18", "steep_20", "narrow")


def _mix(names, weights=(), max_riser=0.22):
  c = stair_mix.default_config()
  c.stairs, c.weights, c.max_riser = tuple(names), tuple(weights), max_riser
  return c


def _surface(boxes, centers_xy, tops, x, y):
  h = np.zeros(x.shape)
  for b, xy, top in zip(boxes, centers_xy, tops):
    inside = stairs.inside_footprint(
        dataclasses.replace(b, center_xy=tuple(xy)), x, y)
    h = np.where(inside & (top > h), top, h)
  return h


def _inside_any(boxes, centers_xy, x, y):
  hit = np.zeros(x.shape, bool)
  for b, xy in zip(boxes, centers_xy):
    hit |= stairs.inside_footprint(
        dataclasses.replace(b, center_xy=tuple(xy)), x, y)
  return hit


@pytest.mark.parametrize("name", STRAIGHT_FAMILY)
def test_slid_base_flight_is_the_named_flight(name):
  """Heights on a 1 cm grid, walls around the corridor, start and goals:
  the env's staircase slid to an entry's tread and width is that entry."""
  own = stairs.build(stairs.scene_spec(name))
  base = stairs.build(BASE.replace(max_riser=own.spec.max_riser))
  riser, tread, width = own.spec.riser, own.spec.tread, own.spec.width
  x0, x1, _, _ = own.bounds
  th = own.spec.wall_thickness
  # Cell centres (off the boxes' edges, which float32 centres blur).
  x, y = np.meshgrid(np.arange(x0 + 0.005, x1, 0.01),
                     np.arange(-width / 2 + 0.005, width / 2, 0.01))
  xw, yw = np.meshgrid(np.arange(x0 - th + 0.005, x1 + th, 0.01),
                       np.arange(-width / 2 - th + 0.005, width / 2 + th, 0.01))

  slid = np.asarray(scene.box_centers(base, riser, tread, width))
  tops = slid[:, 2] + np.array([b.half_size[2] for b in base.solid_boxes])
  got = _surface(base.solid_boxes, slid[:, :2], tops, x, y)
  np.testing.assert_allclose(got, own.surface_height(x, y, riser), atol=1e-6)

  walls = np.asarray(scene.wall_centers(base, tread, width))
  own_walls = [b.center_xy for b in own.wall_boxes]
  assert np.array_equal(_inside_any(base.wall_boxes, walls[:, :2], xw, yw),
                        _inside_any(own.wall_boxes, own_walls, xw, yw))

  for task in ("ascent", "descent"):
    shift = base.start_tread_shift[task] * (tread - BASE.tread)
    assert base.start(task).x + shift == pytest.approx(own.start(task).x)
    assert base.goals[task].center[0] + shift == pytest.approx(
        own.goals[task].center[0])


def test_draw_scales_riser_and_eases_geometry_with_difficulty():
  e = stair_mix.entries(_mix(["steep_20"]), BASE, kick_max=0.12)
  key = jax.random.PRNGKey(0)
  full = stair_mix.draw(e, 0.12, key)
  assert (float(full.riser), float(full.tread), float(full.width)) == (
      pytest.approx(0.20), pytest.approx(0.25), pytest.approx(2.0))
  half = stair_mix.draw(e, 0.06, key)
  assert float(half.riser) == pytest.approx(0.10)
  assert float(half.tread) == pytest.approx(0.275)
  low = stair_mix.draw(e, 0.0001, key)
  assert float(low.tread) == pytest.approx(0.30, abs=1e-4)
  spread = stair_mix.draw(e, 0.16, key)  # the top level's spread, capped
  assert float(spread.riser) == pytest.approx(0.22)
  assert float(spread.tread) == pytest.approx(0.25)


def test_draw_follows_the_weights():
  e = stair_mix.entries(_mix(["straight", "narrow"], (3, 1)), BASE, 0.12)
  keys = jax.random.split(jax.random.PRNGKey(1), 4000)
  kinds = np.asarray(jax.vmap(lambda k: stair_mix.draw(e, 0.12, k).kind)(
      keys))
  assert abs(np.mean(kinds == 0) - 0.75) < 0.03
  assert set(np.unique(kinds)) == {0, 1}


@pytest.mark.parametrize("names, weights, match", [
    (["domestic"], (), "num_steps=12"),
    (["stairs", "steep_18"], (1,), "weights has 1 values for 2"),
    (["stairs"], (0,), "positive sum"),
    (["stiars"], (), "unknown scene 'stiars'"),
])
def test_mix_that_one_model_cannot_hold_is_refused(names, weights, match):
  with pytest.raises(stairs.StairError, match=match):
    stair_mix.entries(_mix(names, weights), BASE, 0.12)


def test_entry_wider_or_longer_than_the_env_staircase_is_refused():
  with pytest.raises(stairs.StairError, match="exceeds env.stairs"):
    stair_mix.entries(_mix(["straight"]), BASE.replace(width=1.5), 0.12)
  with pytest.raises(stairs.StairError, match="max_riser=0.15"):
    stair_mix.entries(_mix(["steep_18"], max_riser=0.15), BASE, 0.12)


def test_no_mix_by_default():
  assert not stair_mix.active(stair_mix.default_config())
  assert isinstance(stair_mix.default_config(), ml_collections.ConfigDict)


# ---------------------------------------------------------------------------
# The env with a mix: what each episode draws is what the physics holds.
# ---------------------------------------------------------------------------

MIX = ("straight", "steep_18", "steep_20", "narrow")


def _mix_env(backend):
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel

  c = env_lib.default_config("descent")  # its start moves with the tread
  c.backend = backend
  c.mix = _mix(MIX)
  c.curriculum.enabled = False  # the full difficulty: each entry itself
  c.curriculum.top_riser_jitter = 0.0
  return env_lib.StairEnv(c)


@pytest.fixture(scope="module", params=["mujoco", "mjx"])
def reset_envs(request):
  e = _mix_env(request.param)
  keys = jax.random.split(jax.random.PRNGKey(5), 16)
  return e, jax.jit(jax.vmap(e.reset))(keys)


def test_simulated_boxes_walls_and_start_are_the_drawn_staircase(reset_envs):
  e, state = reset_envs
  info = state.info
  kinds = np.asarray(info["stairs"])
  assert set(kinds) == {0, 1, 2, 3}  # 16 draws of 4 equal weights
  built, ids = e.arena.built, e.ids
  box_geoms = [e.mj_model.geom(b.name).id for b in built.solid_boxes]
  wall_geoms = [e.mj_model.geom(b.name).id for b in built.wall_boxes]
  geom_xpos = np.asarray(state.pipeline_state.geom_xpos)
  for i, kind in enumerate(kinds):
    own = stairs.build(stairs.scene_spec(MIX[kind]))
    assert float(info["riser"][i]) == pytest.approx(own.spec.riser,
                                                     abs=1e-6)
    assert float(info["tread"][i]) == pytest.approx(own.spec.tread)
    assert float(info["width"][i]) == pytest.approx(own.spec.width)
    want = np.asarray(scene.box_centers(built, own.spec.riser,
                                        own.spec.tread, own.spec.width))
    np.testing.assert_allclose(geom_xpos[i, box_geoms], want, atol=1e-5)
    # The landing's top is the entry's flight height; the side walls
    # stand at its width.
    landing = [j for j, b in enumerate(built.solid_boxes)
               if b.role == "landing"][0]
    top = geom_xpos[i, box_geoms[landing], 2] + built.solid_boxes[
        landing].half_size[2]
    assert top == pytest.approx(own.spec.num_steps * own.spec.riser,
                                abs=1e-5)
    left = [j for j, b in enumerate(built.wall_boxes)
            if b.name == "wall_left"][0]
    assert geom_xpos[i, wall_geoms[left], 1] == pytest.approx(
        own.spec.width / 2 + own.spec.wall_thickness / 2, abs=1e-5)
    # The descent starts on the entry's own landing, its goal 7 m back.
    start = own.start("descent")
    assert float(state.pipeline_state.qpos[i, 0]) == pytest.approx(
        start.x, abs=e.config.start.xy_noise + 1e-5)
    assert float(info["goal_center"][i, 0]) == pytest.approx(
        own.goals["descent"].center[0], abs=1e-5)
  assert len(ids.wall_mocap) == len(built.wall_boxes)


def test_a_staircase_the_mix_cannot_hold_is_refused_at_start():
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel

  c = env_lib.default_config("ascent")
  c.mix = _mix(["straight", "domestic"])
  with pytest.raises(ValueError, match="env.mix.stairs: 'domestic'"):
    env_lib.check_config(c)
  c.mix = _mix(["steep_20"], max_riser=0.35)
  c.curriculum.top_riser_above = 0.1  # 20 cm x 22 / 12 at the top: 37 cm
  with pytest.raises(ValueError, match="above the legs' reach"):
    env_lib.check_config(c)
  c.curriculum.top_riser_above = 0.0
  c.mix = _mix(["steep_20"])
  c.physics_model = "training"
  with pytest.raises(ValueError, match="env.physics_model=full"):
    env_lib.check_config(c)


def test_trainer_logs_each_staircase_share_and_success():
  from quadchair import ppo  # pylint: disable=import-outside-toplevel
  import types  # pylint: disable=import-outside-toplevel

  sums = {k: np.array([v]) for k, v in {
      "episode/done": 10.0, "episode/success": 5.0, "reward/goal": 50.0,
      "stairs/narrow/episodes": 4.0, "stairs/narrow/successes": 1.0,
      "stairs/straight/episodes": 6.0, "stairs/straight/successes": 4.0,
      "curriculum/top_episodes": 300.0}.items()}
  out = ppo.Trainer.summarize(types.SimpleNamespace(steps_per_iteration=100),
                              sums, {})
  assert out["stairs/narrow/share"] == pytest.approx(0.4)
  assert out["stairs/narrow/success"] == pytest.approx(0.25)
  assert out["stairs/straight/success"] == pytest.approx(4 / 6)
  assert "stairs/narrow/episodes" not in out
  assert out["episode/success"] == pytest.approx(0.5)
  assert out["reward/goal"] == pytest.approx(0.5)
  assert out["curriculum/top_episodes"] == pytest.approx(3.0)


# ---------------------------------------------------------------------------
# A curriculum table kept per staircase (env.curriculum.by_stairs).
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def by_stairs_env():
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel

  c = env_lib.default_config("ascent")
  c.mix = _mix(("straight", "steep_20"))
  cc = c.curriculum
  cc.mode, cc.by_stairs = "frontier", True
  cc.distance_levels, cc.kick_levels = 2, 2
  cc.review_share = cc.ahead_share = 0.0  # every reset on its frontier
  e = env_lib.StairEnv(c)
  keys = jax.random.split(jax.random.PRNGKey(2), 16)
  return e, jax.jit(jax.vmap(e.reset))(keys), jax.jit(jax.vmap(e.step))


def test_each_reset_draws_the_level_from_its_staircases_row(by_stairs_env):
  from quadchair import curriculum  # pylint: disable=import-outside-toplevel

  e, state, step = by_stairs_env
  assert state.info["cur_table"].episodes.shape == (16, 2, 4)
  # The straight flight has passed every level, steep_20 none.
  passed = np.zeros((2, 4), np.float32)
  passed[0] = 1.0
  table = curriculum.Table(jp.full((16, 2, 4), 50.0),
                           jp.full((16, 2, 4), 50.0) * passed,
                           jp.broadcast_to(passed, (16, 2, 4)))
  info = {**state.info, "cur_table": table,
          "step": state.info["limit"] - 1}  # every episode times out now
  out = step(state.replace(info=info), jp.zeros((16, e.action_size)))
  assert np.all(np.asarray(out.done) > 0)
  kinds = np.asarray(out.info["stairs"])
  assert set(kinds.tolist()) == {0, 1}
  np.testing.assert_array_equal(np.asarray(out.info["level"]),
                                np.where(kinds == 0, 3, 0))
  # The ended episodes (all on level 0, from the empty table at reset)
  # land in the rows of the staircases they played.
  shared = np.asarray(e.share_curriculum(out).info["cur_table"].episodes[0])
  assert set(np.asarray(state.info["level"]).tolist()) == {0}
  played = np.bincount(np.asarray(state.info["stairs"]), minlength=2)
  want = np.full((2, 4), 50.0)
  want[:, 0] = 50.0 * (1 - 1 / e.config.curriculum.memory) ** played + played
  np.testing.assert_allclose(shared, want, rtol=1e-5)
  metrics = out.metrics
  assert "curriculum/steep_20/frontier" in metrics
  np.testing.assert_array_equal(np.asarray(metrics["curriculum/frontier"]),
                                0.0)  # the lowest staircase's
  np.testing.assert_array_equal(
      np.asarray(metrics["curriculum/straight/frontier"]), 3.0)


def test_by_stairs_without_a_mix_is_refused():
  from quadchair import env as env_lib  # pylint: disable=import-outside-toplevel

  c = env_lib.default_config("ascent")
  c.curriculum.mode, c.curriculum.by_stairs = "frontier", True
  with pytest.raises(ValueError, match="env.mix.stairs"):
    env_lib.check_config(c)
