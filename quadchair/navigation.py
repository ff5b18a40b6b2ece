"""NavMesh-style direction field over a staircase, and its JAX lookup.

Stands in for Unity's NavMesh (seed paper 5.3, unity_reference.md 9): the
direction of travel at every point of the plan view, precomputed once on the
CPU with NumPy/SciPy and looked up per control step in JAX.

Grid: cell (i, j) has its centre at world (x, y) = origin + (j, i) *
resolution; arrays are indexed [row i (y), column j (x)].

Pipeline:
  `rasterize`: surface heights (`StairScene.surface_height`) and wall cells.
  `build_field`:
    walkable: cells whose centre is at least `robot_radius` from every wall
      face (Euclidean distance transform), in the region connected to every
      goal. Adjacent cells (8-neighbourhood, no
      corner cutting) connect if their heights differ by at most `max_step`:
      a riser is walkable, a drop off a landing edge is not.
    distance: geodesic distance (m) to each goal region, by Dijkstra
      (scipy.sparse.csgraph) over a graph whose edges are straight segments
      up to `RAY_CELLS` cells long that stay on connected cells. Long edges
      keep the distance close to the Euclidean geodesic; an 8-neighbour graph
      gives the octile metric, whose gradient snaps to multiples of 45 deg
      (errors up to 22.5 deg).
    direction: minus the gradient of the distance (central differences over
      connected neighbours only), averaged over connected neighbours
      `SMOOTHING_PASSES` times, then projected onto the walkable boundary's
      tangent where it points off the walkable area (so along walls it runs
      parallel to them). Inside a goal region it points at the goal centre. A
      cell whose direction would still step onto a cell it does not connect
      to takes the direction of its steepest connected neighbour instead.
    Cells off the walkable area take the direction of the nearest walkable
    cell and its distance plus the straight distance to it, so lookups near
    walls stay finite.
  `lookup`: bilinear interpolation, renormalised (pure JAX).

Resolution rule: the grid must sample every tread at least twice
(resolution <= tread / 2; for the spiral, the tread at the inner radius), so
no pair of adjacent cells, diagonals included (sqrt(2) res < tread), spans
two risers and reads as a drop.
"""

import dataclasses
import math
from typing import NamedTuple, Sequence

import jax.numpy as jp
import numpy as np
from scipy import ndimage
from scipy import sparse
from scipy.sparse import csgraph

from quadchair import stairs

RAY_CELLS = 5  # longest graph edge, cells along each axis
SMOOTHING_PASSES = 2
PAD_CELLS = 2  # grid margin around the scene bounds
# 8-neighbour offsets (di, dj): row (y) then column (x).
_NEIGHBOURS = tuple(
    (di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)
)


class NavigationError(ValueError):
  """A field that cannot be built or used; the message says what to fix."""


@dataclasses.dataclass(frozen=True, eq=False)
class Heightmap:
  """Plan-view raster of a scene."""

  origin: np.ndarray  # (2,) m, world xy of cell (0, 0)'s centre
  resolution: float  # m, cell side
  heights: np.ndarray  # (H, W) m, surface height
  blocked: np.ndarray  # (H, W) bool, inside a wall box footprint

  def cell_centers(self):
    """World x, y (m) of every cell centre, each (H, W)."""
    return _cell_centers(self.origin, self.resolution, self.heights.shape)


@dataclasses.dataclass(frozen=True, eq=False)
class DirectionField:
  """Precomputed navigation field for G goals (numpy arrays)."""

  origin: np.ndarray  # (2,) m
  resolution: float  # m
  free: np.ndarray  # (H, W) bool, at least robot_radius from walls
  walkable: np.ndarray  # (H, W) bool, free and connected to the goals
  distance: np.ndarray  # (G, H, W) m, geodesic distance to each goal
  direction: np.ndarray  # (G, H, W, 2) unit world-xy direction of travel
  goals: tuple[stairs.GoalBox, ...]
  robot_radius: float  # m
  max_step: float  # m

  def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
    """(row, column) of the cell holding world (x, y); None off the grid."""
    return _cell_of(self.origin, self.resolution, self.walkable.shape, x, y)


class FieldArrays(NamedTuple):
  """The lookup arrays of a DirectionField as jnp arrays (a pytree)."""

  direction: jp.ndarray  # (G, H, W, 2)
  distance: jp.ndarray  # (G, H, W) m
  origin: jp.ndarray  # (2,) m
  resolution: jp.ndarray  # () m

  @classmethod
  def from_field(cls, field: DirectionField) -> "FieldArrays":
    return cls(
        direction=jp.asarray(field.direction, dtype=jp.float32),
        distance=jp.asarray(field.distance, dtype=jp.float32),
        origin=jp.asarray(field.origin, dtype=jp.float32),
        resolution=jp.asarray(field.resolution, dtype=jp.float32),
    )


def _cell_centers(origin, resolution, shape):
  h, w = shape
  xs = origin[0] + resolution * np.arange(w)
  ys = origin[1] + resolution * np.arange(h)
  return np.meshgrid(xs, ys)


def _cell_of(origin, resolution, shape, x, y):
  j = int(round((x - origin[0]) / resolution))
  i = int(round((y - origin[1]) / resolution))
  if 0 <= i < shape[0] and 0 <= j < shape[1]:
    return i, j
  return None


def _narrowest_tread(spec: stairs.StairSpec) -> float | None:
  """Shortest tread (m) along the walking direction; None without stairs."""
  if spec.kind == "flat":
    return None
  if spec.kind == "spiral":
    return spec.spiral_inner_radius * math.radians(spec.spiral_step_angle)
  return spec.tread


def rasterize(
    scene: stairs.StairScene,
    resolution: float = 0.05,
    riser: float | None = None,
) -> Heightmap:
  """Samples heights and wall cells over the scene bounds (+ a margin)."""
  if not resolution > 0:
    raise NavigationError(f"resolution={resolution} m: use a positive value")
  tread = _narrowest_tread(scene.spec)
  if tread is not None and resolution > tread / 2:
    raise NavigationError(
        f"resolution={resolution} m is too coarse for the {tread:.3f} m"
        f" tread: use at most tread / 2 = {tread / 2:.3f} m so adjacent"
        " cells never span two risers"
    )
  xmin, xmax, ymin, ymax = scene.bounds
  pad = PAD_CELLS * resolution
  origin = np.array([xmin - pad, ymin - pad])
  w = int(math.ceil((xmax - xmin) / resolution)) + 2 * PAD_CELLS + 1
  h = int(math.ceil((ymax - ymin) / resolution)) + 2 * PAD_CELLS + 1
  x, y = _cell_centers(origin, resolution, (h, w))
  blocked = np.zeros((h, w), bool)
  for box in scene.wall_boxes:
    blocked |= stairs.inside_footprint(box, x, y)
  heights = scene.surface_height(x, y, riser)
  return Heightmap(origin, float(resolution), heights, blocked)


def _shift(a, di, dj, fill):
  """b[i, j] = a[i + di, j + dj], `fill` off the grid."""
  h, w = a.shape[:2]
  out = np.full_like(a, fill)
  out[max(0, -di) : h - max(0, di), max(0, -dj) : w - max(0, dj)] = a[
      max(0, di) : h - max(0, -di), max(0, dj) : w - max(0, -dj)
  ]
  return out


def _neighbour_edges(free, heights, max_step):
  """{(di, dj): (H, W) bool}: cell connects to its neighbour at (di, dj)."""
  straight = {}
  for di, dj in _NEIGHBOURS:
    if di and dj:
      continue
    near = _shift(heights, di, dj, np.inf)
    straight[di, dj] = (
        free
        & _shift(free, di, dj, False)
        & (np.abs(near - heights) <= max_step)
    )
  edges = dict(straight)
  for di, dj in _NEIGHBOURS:
    if not (di and dj):
      continue
    # No corner cutting: both L-shaped two-step paths must connect.
    via_row = straight[di, 0] & _shift(straight[0, dj], di, 0, False)
    via_col = straight[0, dj] & _shift(straight[di, 0], 0, dj, False)
    edges[di, dj] = via_row & via_col
  return edges


def _ray_offsets(cells):
  """Primitive offsets (di, dj) up to `cells` per axis, one per +/- pair."""
  out = []
  for di in range(0, cells + 1):
    for dj in range(-cells, cells + 1):
      if (di == 0 and dj <= 0) or math.gcd(di, abs(dj)) != 1:
        continue
      out.append((di, dj))
  return out


def _ray_chain(di, dj):
  """8-neighbour steps [(from_offset, step)] tracing segment (0,0)->(di,dj)."""
  n = 2 * max(abs(di), abs(dj))
  cells = []
  for k in range(n + 1):
    c = (int(np.floor(di * k / n + 0.5)), int(np.floor(dj * k / n + 0.5)))
    if not cells or cells[-1] != c:
      cells.append(c)
  return [(a, (b[0] - a[0], b[1] - a[1])) for a, b in zip(cells, cells[1:])]


def _graph(edges, shape, resolution):
  """Sparse graph of straight segments that stay on connected cells."""
  h, w = shape
  index = np.arange(h * w).reshape(h, w)
  rows, cols, weights = [], [], []
  for di, dj in _ray_offsets(RAY_CELLS):
    ok = np.ones(shape, bool)
    for (oi, oj), step in _ray_chain(di, dj):
      ok &= _shift(edges[step], oi, oj, False)
    src = index[ok]
    rows.append(src)
    cols.append(src + di * w + dj)
    weights.append(np.full(src.size, resolution * math.hypot(di, dj)))
  rows, cols = np.concatenate(rows), np.concatenate(cols)
  return sparse.csr_matrix(
      (np.concatenate(weights), (rows, cols)), shape=(h * w, h * w)
  )


def _goal_cells(goal, x, y, free):
  cx, cy = goal.center
  hx, hy = goal.half_size
  return free & (np.abs(x - cx) <= hx) & (np.abs(y - cy) <= hy)


def _descent(dist, edges, walkable, resolution):
  """Minus the gradient (H, W, 2) of `dist`, from connected neighbours."""
  grad = np.zeros(dist.shape + (2,))
  d = np.where(walkable, dist, 0.0)
  for axis, (di, dj) in ((0, (0, 1)), (1, (1, 0))):
    fwd, bwd = edges[di, dj], edges[-di, -dj]
    d_fwd = _shift(d, di, dj, 0.0)
    d_bwd = _shift(d, -di, -dj, 0.0)
    both = fwd & bwd
    grad[..., axis] = (
        np.where(
            both,
            (d_fwd - d_bwd) / 2,
            np.where(fwd, d_fwd - d, np.where(bwd, d - d_bwd, 0.0)),
        )
        / resolution
    )
  return -grad


def _normalize(v):
  n = np.linalg.norm(v, axis=-1, keepdims=True)
  return np.where(n > 1e-9, v / np.maximum(n, 1e-9), 0.0), n[..., 0] > 1e-9


def _smooth(v, edges, passes):
  """Averages vectors over each cell and its connected neighbours."""
  for _ in range(passes):
    total, count = v.copy(), np.ones(v.shape[:2])
    for (di, dj), e in edges.items():
      total += np.where(e[..., None], _shift(v, di, dj, 0.0), 0.0)
      count += e
    v = total / count[..., None]
  return v


def _steps_ok(direction, edges):
  """True where one cell along `direction` lands on a connected neighbour."""
  dj = np.rint(direction[..., 0]).astype(int)
  di = np.rint(direction[..., 1]).astype(int)
  ok = np.zeros(direction.shape[:2], bool)
  for (oi, oj), e in edges.items():
    ok |= (di == oi) & (dj == oj) & e
  return ok


def _steepest_neighbour(dist, to_center, edges, resolution):
  """Unit offset (x, y) to the connected neighbour that descends fastest.

  Ties (inside a goal region, where the distance is 0) go to the neighbour
  that gets closest to the goal centre.
  """
  best = np.full(dist.shape, -np.inf)
  out = np.zeros(dist.shape + (2,))
  for (di, dj), e in edges.items():
    length = resolution * math.hypot(di, dj)
    with np.errstate(invalid="ignore"):  # inf - inf off the walkable area
      drop = dist - _shift(dist, di, dj, np.inf)
      closer = to_center - _shift(to_center, di, dj, np.inf)
      score = np.where(e, (drop + 1e-3 * closer) / length, -np.inf)
    better = score > best
    best = np.where(better, score, best)
    out[better] = np.array([dj, di]) / math.hypot(di, dj)
  return out


def _wall_normal(walkable):
  """Unit normal into the walkable area, and the 3-cell band it is set on."""
  depth = ndimage.distance_transform_edt(walkable)
  gy, gx = np.gradient(depth)
  normal, ok = _normalize(np.stack([gx, gy], axis=-1))
  return normal, ok & (depth <= 3)


def _field_direction(dist, goal, x, y, goal_cells, edges, walkable, resolution):
  """Unit direction (H, W, 2) of one goal on walkable cells (0 elsewhere)."""
  v, _ = _normalize(_descent(dist, edges, walkable, resolution))
  to_center_xy = np.stack([goal.center[0] - x, goal.center[1] - y], axis=-1)
  v = np.where(goal_cells[..., None], _normalize(to_center_xy)[0], v)
  v = _smooth(np.where(walkable[..., None], v, 0.0), edges, SMOOTHING_PASSES)
  normal, band = _wall_normal(walkable)
  inward = np.sum(v * normal, axis=-1)
  v = np.where(
      (band & (inward < 0))[..., None], v - inward[..., None] * normal, v
  )
  v, ok = _normalize(v)
  to_center = np.linalg.norm(to_center_xy, axis=-1)
  fallback = _steepest_neighbour(
      np.where(walkable, dist, np.inf), to_center, edges, resolution
  )
  ok &= _steps_ok(v, edges)
  v = np.where(ok[..., None], v, fallback)
  return np.where(walkable[..., None], v, 0.0)


def build_field(
    heightmap: Heightmap,
    goals: Sequence[stairs.GoalBox],
    robot_radius: float = 0.40,
    max_step: float = 0.30,
) -> DirectionField:
  """Geodesic distance and direction of travel to each goal region.

  Raises:
    NavigationError: no goals, a negative radius or step, a goal region with
      no walkable cell, or goals in areas that do not connect.
  """
  goals = tuple(goals)
  if not goals:
    raise NavigationError("no goals given: pass at least one GoalBox")
  if robot_radius < 0 or max_step < 0:
    raise NavigationError(
        f"robot_radius={robot_radius} m, max_step={max_step} m: use values"
        " >= 0"
    )
  res = heightmap.resolution
  shape = heightmap.heights.shape
  x, y = heightmap.cell_centers()
  if heightmap.blocked.any():
    # Distance from a cell centre to the nearest wall face (m).
    clearance = (ndimage.distance_transform_edt(~heightmap.blocked) - 0.5) * res
  else:
    clearance = np.full(shape, np.inf)
  free = clearance >= robot_radius
  edges = _neighbour_edges(free, heightmap.heights, max_step)
  graph = _graph(edges, shape, res)

  goal_cells, dist = [], []
  for g, goal in enumerate(goals):
    cells = _goal_cells(goal, x, y, free)
    if not cells.any():
      raise NavigationError(
          f"goal {g} at {_fmt_xy(goal.center)} is outside the walkable area"
          f" (no cell of it is on the grid and {robot_radius} m clear of"
          " walls): move it"
      )
    d = csgraph.dijkstra(
        graph, directed=False, indices=np.flatnonzero(cells), min_only=True
    )
    goal_cells.append(cells)
    dist.append(d.reshape(shape))
  dist = np.stack(dist)
  walkable = np.all(np.isfinite(dist), axis=0)
  for g, cells in enumerate(goal_cells):
    if not (cells & walkable).any():
      raise NavigationError(
          f"goal {g} at {_fmt_xy(goals[g].center)} is not connected to the"
          " other goals: build one field per connected area"
      )

  direction = np.stack(
      [
          _field_direction(
              d, goal, x, y, cells & walkable, edges, walkable, res
          )
          for d, goal, cells in zip(dist, goals, goal_cells)
      ]
  )
  # Off the walkable area: copy the nearest walkable cell.
  _, (ni, nj) = ndimage.distance_transform_edt(~walkable, return_indices=True)
  gap = res * np.hypot(
      ni - np.arange(shape[0])[:, None], nj - np.arange(shape[1])[None, :]
  )
  direction = direction[:, ni, nj]
  distance = dist[:, ni, nj] + gap
  return DirectionField(
      origin=np.asarray(heightmap.origin, float),
      resolution=res,
      free=free,
      walkable=walkable,
      distance=distance,
      direction=direction,
      goals=goals,
      robot_radius=float(robot_radius),
      max_step=float(max_step),
  )


def _fmt_xy(xy) -> str:
  return f"({xy[0]:.2f}, {xy[1]:.2f})"


def check_reachable(
    field: DirectionField,
    scene: stairs.StairScene,
    task: str,
    goal_index: int = 0,
) -> float:
  """Geodesic distance (m) from the `task` start to goal `goal_index`.

  Raises:
    NavigationError: the start is off the grid, too close to a wall, or not
      connected to the goal.
  """
  start = scene.starts[task]
  where = _fmt_xy((start.x, start.y))
  cell = field.cell_of(start.x, start.y)
  if cell is None:
    raise NavigationError(f"{task} start {where} is off the field's grid")
  if not field.free[cell]:
    raise NavigationError(
        f"{task} start {where} is closer than robot_radius="
        f"{field.robot_radius} m to a wall: move the start"
    )
  if not field.walkable[cell]:
    goal = field.goals[goal_index]
    raise NavigationError(
        f"goal {goal_index} at {_fmt_xy(goal.center)} is unreachable from"
        f" the {task} start {where}: every path is cut by walls or by height"
        f" steps over max_step={field.max_step} m"
    )
  return float(field.distance[(goal_index,) + cell])


def _interpolate(values, origin, resolution, goal_index, xy):
  """Bilinear interpolation of values[goal_index] at world `xy` (...,2)."""
  h, w = values.shape[1:3]
  xy = jp.asarray(xy)
  u = jp.clip((xy[..., 0] - origin[0]) / resolution, 0.0, w - 1.0)
  v = jp.clip((xy[..., 1] - origin[1]) / resolution, 0.0, h - 1.0)
  j0 = jp.minimum(jp.floor(u), w - 2).astype(jp.int32)
  i0 = jp.minimum(jp.floor(v), h - 2).astype(jp.int32)
  tu, tv = u - j0, v - i0
  g = jp.asarray(goal_index, dtype=jp.int32)
  extra = (None,) * (values.ndim - 3)
  tu, tv = tu[(...,) + extra], tv[(...,) + extra]
  return (
      (1 - tu) * (1 - tv) * values[g, i0, j0]
      + tu * (1 - tv) * values[g, i0, j0 + 1]
      + (1 - tu) * tv * values[g, i0 + 1, j0]
      + tu * tv * values[g, i0 + 1, j0 + 1]
  ), values[g, jp.rint(v).astype(jp.int32), jp.rint(u).astype(jp.int32)]


def lookup(direction, origin, resolution, goal_index, xy) -> jp.ndarray:
  """Unit world direction (..., 2) of travel at world `xy` (..., 2).

  direction: (G, H, W, 2) field; goal_index: (...) int, which goal. Off the
  grid the position is clamped to the nearest cell.
  """
  d, nearest = _interpolate(direction, origin, resolution, goal_index, xy)
  n = jp.linalg.norm(d, axis=-1, keepdims=True)
  return jp.where(n > 1e-6, d / jp.maximum(n, 1e-6), nearest)


def lookup_distance(distance, origin, resolution, goal_index, xy):
  """Geodesic distance (m) to the goal at world `xy`, bilinear."""
  return _interpolate(distance, origin, resolution, goal_index, xy)[0]


def body_twist(direction_world, yaw) -> jp.ndarray:
  """World direction (..., 2) -> body frame (forward, left) for heading yaw."""
  d = jp.asarray(direction_world)
  c, s = jp.cos(yaw), jp.sin(yaw)
  return jp.stack(
      [c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1
  )
