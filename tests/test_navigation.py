"""Tests of quadchair.navigation: fields, JAX lookup and input errors."""

import dataclasses
import functools
import math

import jax
import jax.numpy as jp
import numpy as np
import pytest

from quadchair import navigation
from quadchair import stairs

SCENES = ("stairs", "l_shaped", "spiral")
TASKS = ("ascent", "descent")
STEP = 0.05  # m per kinematic step


@functools.lru_cache(maxsize=None)
def _scene(name):
  return stairs.build(stairs.scene_spec(name))


@functools.lru_cache(maxsize=None)
def _field(name):
  scene = _scene(name)
  heightmap = navigation.rasterize(scene)
  field = navigation.build_field(heightmap, [scene.goals[t] for t in TASKS])
  return heightmap, field


@functools.partial(jax.jit, static_argnames="steps")
def _follow(arrays, goal_index, xy, steps):
  """Moves points `xy` (N, 2) STEP m along the field, `steps` times."""

  def body(p, _):
    d = navigation.lookup(
        arrays.direction, arrays.origin, arrays.resolution, goal_index, p
    )
    return p + STEP * d, None

  return jax.lax.scan(body, xy, None, steps)[0]


def _inside(goal, xy):
  return np.all(np.abs(xy - np.asarray(goal.center)) <= goal.half_size, axis=-1)


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("task", TASKS)
def test_following_the_field_reaches_the_goal(name, task):
  _, field = _field(name)
  g = TASKS.index(task)
  rng = np.random.default_rng(0)
  cells = np.argwhere(field.walkable)
  pick = cells[rng.choice(len(cells), 100, replace=False)]
  xy = field.origin + field.resolution * pick[:, ::-1]
  longest = field.distance[g][field.walkable].max()
  steps = int(1.3 * longest / STEP) + 40
  end = _follow(
      navigation.FieldArrays.from_field(field),
      g,
      jp.asarray(xy, jp.float32),
      steps,
  )
  assert np.all(_inside(field.goals[g], np.asarray(end)))
  # The start poses of the scene reach both goals too.
  for goal_index in range(len(TASKS)):
    assert (
        navigation.check_reachable(field, _scene(name), task, goal_index) >= 0.0
    )


@pytest.mark.parametrize("name", SCENES)
def test_direction_is_unit_and_never_points_off_the_walkable_area(name):
  heightmap, field = _field(name)
  ii, jj = np.nonzero(field.walkable)
  for g in range(len(TASKS)):
    d = field.direction[g, ii, jj]
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-9)
    ni = ii + np.rint(d[:, 1]).astype(int)
    nj = jj + np.rint(d[:, 0]).astype(int)
    assert np.all(field.walkable[ni, nj])
    assert not np.any(heightmap.blocked[ni, nj])
    step = np.abs(heightmap.heights[ni, nj] - heightmap.heights[ii, jj])
    assert np.all(step <= field.max_step)


def test_direction_runs_parallel_to_the_corridor_walls():
  _, field = _field("stairs")
  rows = np.nonzero(field.walkable.any(axis=1))[0]
  for g in range(len(TASKS)):
    for row, outward in ((rows[0], -1.0), (rows[-1], 1.0)):
      d_y = field.direction[g, row][field.walkable[row], 1]
      assert np.all(outward * d_y <= 1e-9)  # never towards the wall


def test_field_geometry():
  heightmap, field = _field("stairs")
  scene = _scene("stairs")
  assert heightmap.resolution == 0.05
  x, y = heightmap.cell_centers()
  xmin, xmax, ymin, ymax = scene.bounds
  assert x.min() < xmin and x.max() > xmax
  assert y.min() < ymin and y.max() > ymax
  # Walls are blocked; the walkable corridor keeps robot_radius from them.
  side = (np.abs(y) > 1.02) & (np.abs(y) < 1.08) & (x > xmin) & (x < xmax)
  assert heightmap.blocked[side].all()
  assert not field.walkable[np.abs(y) > 1.0 - field.robot_radius + 1e-6].any()
  walk_y = y[field.walkable]
  assert walk_y.max() == pytest.approx(0.6, abs=0.051)
  # Straight corridor: the geodesic is the straight distance to the box.
  start = scene.starts["ascent"]
  d = navigation.check_reachable(field, scene, "ascent", 0)
  goal = scene.goals["ascent"]
  assert d == pytest.approx(
      goal.center[0] - goal.half_size[0] - start.x, abs=0.06
  )


def test_multi_goal_curriculum_field():
  scene = _scene("stairs")
  fractions = np.linspace(0.1, 1.0, 10)
  goals = [scene.goal("ascent", f) for f in fractions]
  field = navigation.build_field(navigation.rasterize(scene), goals)
  assert field.distance.shape[0] == 10
  dist = [
      navigation.check_reachable(field, scene, "ascent", g) for g in range(10)
  ]
  assert np.all(np.diff(dist) > 0)
  arrays = navigation.FieldArrays.from_field(field)
  start = jp.array([scene.starts["ascent"].x, 0.0])
  got = jax.jit(
      jax.vmap(
          lambda g: navigation.lookup_distance(
              arrays.distance, arrays.origin, arrays.resolution, g, start
          )
      )
  )(jp.arange(10))
  np.testing.assert_allclose(got, dist, atol=1e-4)


def test_lookup_interpolates_clamps_and_vmaps():
  _, field = _field("l_shaped")
  arrays = navigation.FieldArrays.from_field(field)
  look = jax.jit(navigation.lookup)
  # At cell centres the lookup returns the cell's direction.
  ii, jj = np.nonzero(field.walkable)
  sel = slice(None, None, 97)
  xy = field.origin + field.resolution * np.stack([jj[sel], ii[sel]], -1)
  for g in range(len(TASKS)):
    got = look(
        arrays.direction,
        arrays.origin,
        arrays.resolution,
        jp.full(len(xy), g),
        jp.asarray(xy, jp.float32),
    )
    np.testing.assert_allclose(
        got, field.direction[g, ii[sel], jj[sel]], atol=1e-5
    )
  # Per-point goal indices under vmap; unit length between cells; off the
  # grid the nearest cell is used.
  rng = np.random.default_rng(1)
  pts = jp.asarray(rng.uniform(-6, 8, (512, 2)), jp.float32)
  goal_index = jp.asarray(rng.integers(0, 2, 512))
  got = jax.vmap(
      lambda g, p: navigation.lookup(
          arrays.direction, arrays.origin, arrays.resolution, g, p
      )
  )(goal_index, pts)
  assert got.shape == (512, 2)
  np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-5)
  far = look(
      arrays.direction,
      arrays.origin,
      arrays.resolution,
      0,
      jp.array([-50.0, -50.0]),
  )
  np.testing.assert_allclose(far, field.direction[0, 0, 0], atol=1e-6)


@pytest.mark.parametrize(
    "direction, yaw, expected",
    [
        ((1.0, 0.0), 0.0, (1.0, 0.0)),
        ((0.0, 1.0), 0.0, (0.0, 1.0)),  # goal to the left
        ((0.0, 1.0), math.pi / 2, (1.0, 0.0)),
        ((1.0, 0.0), math.pi / 2, (0.0, -1.0)),
        ((-1.0, 0.0), 0.0, (-1.0, 0.0)),  # behind: descent walks backwards
    ],
)
def test_body_twist(direction, yaw, expected):
  got = navigation.body_twist(jp.asarray(direction), yaw)
  np.testing.assert_allclose(got, expected, atol=1e-6)


def test_goal_outside_the_walkable_area_raises():
  heightmap, _ = _field("stairs")
  for goal in (
      stairs.GoalBox((0.0, 1.05), (0.05, 0.05)),  # in a wall
      stairs.GoalBox((0.0, 0.9), (0.1, 0.1)),  # too near it
      stairs.GoalBox((20.0, 0.0)),
  ):  # off the grid
    with pytest.raises(
        navigation.NavigationError, match="outside the walkable area"
    ):
      navigation.build_field(heightmap, [goal])


def test_goal_unreachable_from_the_start_raises():
  scene = _scene("stairs")
  heightmap = navigation.rasterize(scene)
  # Risers of 0.12 m cannot be climbed with max_step 0.05 m.
  field = navigation.build_field(
      heightmap, [scene.goals["ascent"]], max_step=0.05
  )
  with pytest.raises(navigation.NavigationError, match="unreachable"):
    navigation.check_reachable(field, scene, "ascent")
  # A goal in the closed-off area beside the L-shaped stair's second flight.
  scene = _scene("l_shaped")
  field = navigation.build_field(
      navigation.rasterize(scene), [stairs.GoalBox((-2.0, 4.0))]
  )
  with pytest.raises(navigation.NavigationError, match="unreachable"):
    navigation.check_reachable(field, scene, "ascent")
  with pytest.raises(navigation.NavigationError, match="not connected"):
    navigation.build_field(
        navigation.rasterize(scene),
        [scene.goals["ascent"], stairs.GoalBox((-2.0, 4.0))],
    )


def test_start_too_close_to_a_wall_raises():
  scene = _scene("stairs")
  _, field = _field("stairs")
  moved = dataclasses.replace(
      scene, starts={**scene.starts, "ascent": stairs.Pose2D(-2.0, 0.8, 0.0)}
  )
  with pytest.raises(navigation.NavigationError, match="robot_radius"):
    navigation.check_reachable(field, moved, "ascent")


@pytest.mark.parametrize("name, resolution", [("stairs", 0.2), ("spiral", 0.1)])
def test_grid_too_coarse_for_the_tread_raises(name, resolution):
  with pytest.raises(navigation.NavigationError, match="tread / 2") as info:
    navigation.rasterize(_scene(name), resolution=resolution)
  assert "\n" not in str(info.value)
