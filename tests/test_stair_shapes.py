"""Turning staircases in a mix (quadchair.stair_shapes, shaped_arena).

A mix of the paper's flight, a steep one, the L-shaped and both spirals
in one model's box slots: for each entry the arena's staircase (surface,
walls, start, goals, navigation field, mocap poses, box sizes) equals that
staircase built on its own.
"""

import jax
import jax.numpy as jp
import numpy as np
import pytest

from quadchair import arena as arena_lib
from quadchair import env as env_lib
from quadchair import navigation
from quadchair import scene
from quadchair import shaped_arena
from quadchair import stair_mix
from quadchair import stair_shapes
from quadchair import stairs

MIX = ("straight", "steep_18", "l_shaped", "spiral_12", "spiral")


def _config(task):
  c = env_lib.default_config(task)
  c.mix.stairs = MIX
  c.start.xy_noise = 0.0
  c.start.yaw_noise_deg = 0.0
  return c


@pytest.fixture(scope="module", params=("ascent", "descent"))
def world(request):
  """(config, arena, tallest riser) of the mix for one task."""
  c = _config(request.param)
  spec = scene.spec_from(c.stairs.to_dict())
  tallest = env_lib.tallest_riser(c, spec)
  spec = spec.replace(riser=tallest, max_riser=max(spec.max_riser, tallest))
  mix = stair_mix.entries(c.mix, spec, c.curriculum.kick_max)
  layouts = shaped_arena.layout_scenes(mix, tallest)
  slots = stair_shapes.slots_for([stairs.build(spec), *layouts])
  model, built = scene.load(spec, c.task, slide=True, slots=slots)
  ids = scene.Ids.resolve(model, built)
  arena = shaped_arena.ShapedArena(c, built, layouts, ids, model.nmocap,
                                   np.asarray(model.key_qpos[0]), 0.5)
  return c, arena, tallest


def _own(name, tallest):
  spec = stairs.scene_spec(name)
  return stairs.build(spec.replace(riser=tallest,
                                   max_riser=max(spec.max_riser, tallest)))


def _draw(arena, i):
  m = arena.mix
  return stair_mix.Draw(jp.int32(i), jp.float32(m.riser[i]),
                        jp.float32(m.tread[i]), jp.float32(m.width[i]))


def _grid(built, step=0.05):
  """Plan points over `built`'s bounds, off the boxes' edges (which lie on
  whole centimetres, where float32 and float64 may pick either box)."""
  x0, x1, y0, y1 = built.bounds
  xs, ys = np.meshgrid(np.arange(x0 + 0.0137, x1, step),
                       np.arange(y0 + 0.0137, y1, step))
  return np.stack([xs.ravel(), ys.ravel()], -1)


def test_spirals_share_one_layout_and_turning_entries_keep_the_base_tread():
  c = _config("ascent")
  spec = scene.spec_from(c.stairs.to_dict())
  mix = stair_mix.entries(c.mix, spec, c.curriculum.kick_max)
  assert [s.kind for s in mix.layouts] == ["l_shaped", "spiral"]
  assert mix.shape.tolist() == [0, 0, 1, 2, 2]
  np.testing.assert_allclose(mix.tread[2:], spec.tread)
  np.testing.assert_allclose(mix.width[2:], spec.width)
  assert mix.riser.tolist() == [0.12, 0.18, 0.12, 0.12, 0.16]


@pytest.mark.parametrize("i", range(len(MIX)))
def test_each_entry_is_its_own_staircase(world, i):
  c, arena, tallest = world
  flight = _draw(arena, i)
  own = _own(MIX[i], tallest)
  riser = float(flight.riser)
  # Surface on a 5 cm grid over the staircase's own plan.
  xy = _grid(own)
  got = jax.jit(jax.vmap(lambda p: arena.surface_height(flight, p)))(xy)
  want = own.surface_height(xy[:, 0], xy[:, 1], riser)
  np.testing.assert_allclose(got, want, atol=1e-5)
  boxes = arena.box_centers(flight)
  assert np.all(np.asarray(boxes[len(own.solid_boxes):, 1]) < -50)
  if MIX[i] in ("straight", "steep_18"):
    return  # slid walls: tests/test_stair_mix.py
  # Walls: its own first, the rest of the slots parked far off the plan.
  n = len(own.wall_boxes)
  walls, wall_set = arena.walls_at(flight), arena.walls_set_at(flight)
  np.testing.assert_allclose(
      walls[:n], [b.center(own.spec.riser) for b in own.wall_boxes],
      atol=1e-5)
  np.testing.assert_allclose(wall_set.half[:n],
                             [b.half_size for b in own.wall_boxes], atol=1e-6)
  np.testing.assert_allclose(wall_set.cos[:n],
                             np.cos([b.yaw for b in own.wall_boxes]),
                             atol=1e-6)
  assert np.all(np.asarray(walls[n:, 1]) < -50)


@pytest.mark.parametrize("i", (2, 3, 4))
def test_a_turning_entry_starts_and_ends_where_its_own_staircase_does(world,
                                                                      i):
  c, arena, tallest = world
  flight = _draw(arena, i)
  own = _own(MIX[i], tallest)
  start = own.start(c.task)
  qpos = arena.start_qpos(jax.random.PRNGKey(0), flight)
  np.testing.assert_allclose(qpos[:2], [start.x, start.y], atol=1e-5)
  np.testing.assert_allclose(float(qpos[2]),
                             own.surface_height(start.x, start.y,
                                                float(flight.riser)) + 0.5,
                             atol=1e-5)
  yaw = 2 * np.arctan2(float(qpos[6]), float(qpos[3]))
  np.testing.assert_allclose(np.cos(yaw - start.yaw), 1.0, atol=1e-6)
  goal = own.goal(c.task)
  for g in range(len(arena.goal_centers)):  # every level: the full goal
    np.testing.assert_allclose(arena.goal_at(g, flight), goal.center,
                               atol=1e-5)
    np.testing.assert_allclose(arena.goal_half_at(g, flight), goal.half_size)
  # The direction field to it: its own, on its own grid.
  field = navigation.FieldArrays.from_field(navigation.build_field(
      navigation.rasterize(own, c.nav.resolution), [goal],
      robot_radius=c.nav.robot_radius))
  info = {"stairs": flight.kind, "goal_index": jp.int32(0),
          "origin": arena.origin(flight)}
  xy = _grid(own, 0.2)
  got = jax.vmap(lambda p: arena.nav_direction(info, p))(xy)
  want = navigation.lookup(field.direction, field.origin, field.resolution,
                           0, xy)
  np.testing.assert_allclose(got, want, atol=1e-5)
  got = jax.vmap(lambda p: arena.goal_distance(info, p))(xy)
  want = navigation.lookup_distance(field.distance, field.origin,
                                    field.resolution, 0, xy)
  np.testing.assert_allclose(got, want, atol=1e-4)
  np.testing.assert_allclose(arena.bounds_at(flight),
                             np.add(own.bounds, [-1, 1, -1, 1]), atol=1e-6)


def test_straight_entries_answer_as_in_a_mix_of_straight_flights(world):
  """The paper's flight and steep_18 (slid) as the plain arena of a mix of
  straight flights alone gives them: boxes, surface, goals, field."""
  c, arena, _ = world
  c2 = _config(c.task)
  c2.mix.stairs = MIX[:2]
  ids, nmocap = arena._ids, arena._nmocap  # pylint: disable=protected-access
  plain = arena_lib.Arena(c2, arena.built, ids, nmocap, np.zeros(1), 0.5)
  xy = _grid(arena.built, 0.25)
  for i in (0, 1):
    flight = _draw(arena, i)
    np.testing.assert_allclose(arena.box_centers(flight),
                               plain.box_centers(flight), atol=1e-6)
    np.testing.assert_allclose(arena.walls_at(flight), plain.walls_at(flight),
                               atol=1e-6)
    surface = jax.vmap(lambda p, a=arena, f=flight: a.surface_height(f, p))
    plain_surface = jax.vmap(lambda p, f=flight: plain.surface_height(f, p))
    np.testing.assert_allclose(surface(xy), plain_surface(xy), atol=1e-6)
    for g in range(len(arena.goal_centers)):
      np.testing.assert_allclose(arena.goal_at(g, flight),
                                 plain.goal_at(g, flight), atol=1e-6)
      info = {"stairs": flight.kind, "goal_index": jp.int32(g),
              "origin": arena.origin(flight)}
      np.testing.assert_allclose(
          jax.vmap(lambda p, i=info: arena.nav_direction(i, p))(xy),
          jax.vmap(lambda p, i=info: plain.nav_direction(i, p))(xy),
          atol=1e-6)


def test_mocap_and_sizes_lay_out_the_entry(world):
  c, arena, tallest = world
  for i in (0, 2, 4):
    flight = _draw(arena, i)
    own = _own(MIX[i], tallest)
    ids = arena._ids  # pylint: disable=protected-access
    pos = arena.mocap_pos(flight, 0)
    quat = arena.mocap_quat(flight)
    n = len(own.solid_boxes)
    np.testing.assert_allclose(pos[ids.box_mocap], arena.box_centers(flight),
                               atol=1e-6)
    yaw = np.array([b.yaw for b in own.solid_boxes])
    np.testing.assert_allclose(quat[ids.box_mocap[:n]],
                               np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw,
                                         np.sin(yaw / 2)], -1), atol=1e-6)
    size = arena.geom_size(flight.kind)
    assert size.shape == (len(ids.box_geoms) + len(ids.wall_geoms), 3)
    np.testing.assert_allclose(size[:n],
                               [b.half_size for b in own.solid_boxes],
                               atol=1e-6)
    np.testing.assert_allclose(quat[ids.goal_mocap], [1, 0, 0, 0])


# ---------------------------------------------------------------------------
# The env: what a reset draws is what the physics simulates.
# ---------------------------------------------------------------------------

TURNING_MIX = ("straight", "l_shaped", "spiral")


def _turning_reset(backend):
  """(env, the state of 9 resets) of the turning mix on `backend`."""
  c = env_lib.default_config("ascent")
  c.backend = backend
  c.mujoco_threads = 1
  c.mix.stairs = TURNING_MIX
  c.curriculum.enabled = False  # the full difficulty: each entry itself
  c.curriculum.top_riser_jitter = 0.0
  c.lidar.num_azimuth = 4
  c.lidar.layers_deg = (0.0,)
  # No start noise: 3 of 16 noisy starts on the spiral touch its column or
  # wall standing still, in its own scene as here.
  c.start.xy_noise = 0.0
  c.start.yaw_noise_deg = 0.0
  e = env_lib.StairEnv(c)
  keys = jax.random.split(jax.random.PRNGKey(5), 9)
  return e, jax.jit(jax.vmap(e.reset))(keys)


@pytest.fixture(scope="module", params=["mujoco", "mjx"])
def reset_envs(request):
  return _turning_reset(request.param)


def test_a_reset_lays_the_drawn_staircase_into_the_model(reset_envs):
  e, state = reset_envs
  kinds = np.asarray(state.info["stairs"])
  assert set(kinds) == {0, 1, 2}
  ids, d = e.ids, state.pipeline_state
  geom_xpos = np.asarray(d.geom_xpos)
  geom_xmat = np.asarray(d.geom_xmat).reshape(len(kinds), -1, 3, 3)
  for i, kind in enumerate(kinds):
    info = jax.tree_util.tree_map(lambda x, i=i: x[i], state.info)
    flight = e.arena.flight_of(info)
    own = stairs.build(stairs.scene_spec(TURNING_MIX[kind]))
    n = len(own.solid_boxes)
    np.testing.assert_allclose(float(flight.riser), own.spec.riser,
                               atol=1e-6)
    # Boxes where and as turned as the staircase's own, walls likewise.
    np.testing.assert_allclose(
        geom_xpos[i, ids.box_geoms[:n]],
        [b.center(own.spec.riser) for b in own.solid_boxes], atol=1e-5)
    yaw = np.arctan2(geom_xmat[i, ids.box_geoms[:n], 1, 0],
                     geom_xmat[i, ids.box_geoms[:n], 0, 0])
    np.testing.assert_allclose(np.cos(yaw - [b.yaw for b in own.solid_boxes]),
                               1.0, atol=1e-6)
    if kind:  # turning: its own walls (straight ones slide: test_stair_mix)
      w = len(own.wall_boxes)
      np.testing.assert_allclose(geom_xpos[i, ids.wall_geoms[:w], :2],
                                 [b.center_xy for b in own.wall_boxes],
                                 atol=1e-5)
      np.testing.assert_allclose(geom_xpos[i, ids.wall_geoms],
                                 e.arena.walls_at(flight), atol=1e-5)
    # The robot stands on it at the staircase's own start.
    start = own.start("ascent")
    qpos = np.asarray(d.qpos[i])
    np.testing.assert_allclose(qpos[:2], [start.x, start.y], atol=1e-5)
    above = qpos[2] - float(e.arena.surface_height(flight, d.qpos[i][:2]))
    assert above == pytest.approx(e.stand_height, abs=1e-4)


def test_the_robot_stands_on_the_laid_out_boxes():
  """Standing still for 0.5 s on each drawn staircase (C MuJoCo; MJX's
  contacts on shaped boxes: tests/test_physics_shapes.py): no fall, no
  touch, the trunk at its standing height above that staircase's surface;
  and each sim's boxes have the drawn staircase's sizes."""
  e, state = _turning_reset("mujoco")
  host = e.physics._host  # pylint: disable=protected-access
  sizes = host._batch(9).expand("geom_size")  # pylint: disable=protected-access
  for i, kind in enumerate(np.asarray(state.info["stairs"])):
    np.testing.assert_allclose(
        sizes[i, np.concatenate([e.ids.box_geoms, e.ids.wall_geoms])],
        e.arena.geom_size(kind), rtol=1e-6)
    own = stairs.build(stairs.scene_spec(TURNING_MIX[kind]))
    n = len(own.solid_boxes)
    np.testing.assert_allclose(sizes[i, e.ids.box_geoms[:n], :2],
                               [b.half_size[:2] for b in own.solid_boxes],
                               rtol=1e-6)
  step = jax.jit(jax.vmap(e.step))
  action = jp.zeros((state.obs["state"].shape[0], e.action_size))
  for _ in range(25):
    state = step(state, action)
  assert not np.any(np.asarray(state.done))
  d = state.pipeline_state
  for i in range(action.shape[0]):
    info = jax.tree_util.tree_map(lambda x, i=i: x[i], state.info)
    above = float(d.qpos[i][2]) - float(
        e.arena.surface_height(e.arena.flight_of(info), d.qpos[i][:2]))
    assert above == pytest.approx(e.stand_height, abs=0.05)
