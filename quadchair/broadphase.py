"""An exact MJX broadphase for the training variant: nearby boxes only.

MJX runs its narrow phase on every candidate geom pair on every physics
step: in the variant the 12 colliders (`variant.COLLIDERS`) against every
stair box, 120 sphere- and capsule-box pairs of 132, a third of an
`mjx.step` on the CPU (experiments/benchmarks.md). A collider reaches only
the boxes next to it, so `step` keeps, for each collider, the `keep` boxes
with the smallest lower bound on their distance and runs MJX's own narrow
phase and contact selection on those.

Exact by construction: `keep` is the most box footprints that any point of
the scene's plan has within the collider's reach (`reach_count`); the boxes
are columns standing on the floor, so every box a collider touches is among
its `keep` nearest. A dropped pair would have been a separated contact slot
(dist >= margin), which MJX makes inactive (no Jacobian, no force).
Everything else is `mjx.step` as MuJoCo-MJX 3.17 composes it.
"""

import dataclasses

import jax
import jax.numpy as jp
import mujoco
from mujoco.mjx._src import collision_driver  # pylint: disable=protected-access
from mujoco.mjx._src import constraint  # pylint: disable=protected-access
from mujoco.mjx._src import forward  # pylint: disable=protected-access
from mujoco.mjx._src import sensor  # pylint: disable=protected-access
from mujoco.mjx._src import smooth  # pylint: disable=protected-access
from mujoco.mjx._src import solver  # pylint: disable=protected-access
import numpy as np

GRID = 0.01  # m, plan grid of `reach_count`
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_INTEGRATORS = {
    int(mujoco.mjtIntegrator.mjINT_EULER): forward.euler,
    int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): forward.implicit,
}


@dataclasses.dataclass(frozen=True)
class Cull:
  """One collision group's culling: colliders x boxes, `keep` per row."""

  table: np.ndarray  # (ncollider, nbox) index of each pair in the group
  colliders: np.ndarray  # (ncollider,) geom ids
  boxes: np.ndarray  # (nbox,) geom ids
  reach: np.ndarray  # (ncollider,) m, farthest collider point from centre
  keep: int


def reach(m: mujoco.MjModel, geom: int) -> float:
  """Farthest distance (m) of a sphere's or capsule's surface from its
  centre."""
  t, size = int(m.geom_type[geom]), m.geom_size[geom]
  if t == _SPHERE:
    return float(size[0])
  if t == _CAPSULE:
    return float(size[0] + size[1])
  raise ValueError(f"broadphase: geom {geom} is neither sphere nor capsule")


def footprints(m: mujoco.MjModel, boxes) -> tuple[np.ndarray, ...]:
  """(centre (n, 2), plan axes (n, 2, 2), half sizes (n, 2)) of upright
  boxes at the model's default pose; ValueError for a tilted box."""
  d = mujoco.MjData(m)
  mujoco.mj_kinematics(m, d)
  rot = d.geom_xmat[boxes].reshape(-1, 3, 3)
  if not np.allclose(np.abs(rot[:, 2, 2]), 1.0, atol=1e-9):
    raise ValueError("broadphase: a scene box is not upright")
  return (d.geom_xpos[boxes, :2], rot[:, :2, :2],
          m.geom_size[boxes, :2])


def reach_count(m: mujoco.MjModel, boxes, radius: float) -> int:
  """The most box footprints within `radius` (m) of one plan point, over a
  GRID covering the scene (conservatively: each grid point counts what any
  point of its cell could)."""
  centre, axes, half = footprints(m, boxes)
  corner = np.abs(axes) @ half[:, :, None]
  lo = (centre - corner[..., 0]).min(0) - radius
  hi = (centre + corner[..., 0]).max(0) + radius
  xs, ys = (np.arange(lo[i], hi[i] + GRID, GRID) for i in range(2))
  pts = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
  count = np.zeros(len(pts), int)
  for c, a, h in zip(centre, axes, half):
    local = np.abs((pts - c) @ a)  # columns of `a` are the box's plan axes
    gap = np.linalg.norm(np.maximum(local - h, 0.0), axis=1)
    count += gap <= radius + GRID / np.sqrt(2)
  return int(count.max())


def plan(m: mujoco.MjModel) -> dict:
  """{collision group key: Cull} for the groups of spheres or capsules
  against boxes that pair every collider with the same boxes."""
  out = {}
  for key, pairs in collision_driver._geom_groups(m).items():  # pylint: disable=protected-access
    if tuple(int(t) for t in key.types) not in ((_SPHERE, _BOX),
                                                (_CAPSULE, _BOX)):
      continue
    g1 = sorted({p[0] for p in pairs})
    g2 = sorted({p[1] for p in pairs})
    where = {(p[0], p[1]): i for i, p in enumerate(pairs)}
    if len(where) != len(g1) * len(g2):
      continue  # not a full grid of pairs
    table = np.array([[where[a, b] for b in g2] for a in g1])
    radii = np.array([reach(m, g) for g in g1])
    keep = max(reach_count(m, g2, r) for r in radii)
    if keep < len(g2):
      out[key] = Cull(table, np.array(g1), np.array(g2), radii, keep)
  return out


def nearest(cull: Cull, m, d) -> jax.Array:
  """Group indices of each collider's `keep` nearest boxes, by a lower
  bound on their distance: centre-to-box distance minus the reach."""
  rot = d.geom_xmat[cull.boxes]  # (nbox, 3, 3)
  rel = d.geom_xpos[cull.colliders][:, None] - d.geom_xpos[cull.boxes][None]
  local = jp.einsum("bji,cbj->cbi", rot, rel)
  half = m.geom_size[cull.boxes][None]
  gap = jp.linalg.norm(jp.maximum(jp.abs(local) - half, 0.0), axis=-1)
  _, idx = jax.lax.top_k(-(gap - jp.asarray(cull.reach)[:, None]),
                         cull.keep)
  return jp.take_along_axis(jp.asarray(cull.table), idx, axis=1).reshape(-1)


def collision(m, d, culls: dict):
  """`mjx.collision` with the `culls`' pairs reduced to nearby boxes."""
  if d._impl.ncon == 0:  # pylint: disable=protected-access
    return d
  limit = collision_driver._numeric(m, "max_contact_points")  # pylint: disable=protected-access
  groups = collision_driver._contact_groups(m, d)  # pylint: disable=protected-access
  for key, contact in groups.items():
    if key in culls:
      idx = nearest(culls[key], m, d)
      contact = jax.tree_util.tree_map(lambda x, i=idx: x[i], contact)
    func = collision_driver._COLLISION_FUNC[key.types]  # pylint: disable=protected-access
    dist, pos, frame = func(m, d, key, contact.geom)
    if func.ncon > 1:
      contact = jax.tree_util.tree_map(
          lambda x, r=func.ncon: jp.repeat(x, r, axis=0), contact)
    groups[key] = contact.replace(dist=dist, pos=pos, frame=frame)
  by_dim = {}
  for key, contact in groups.items():
    by_dim.setdefault(key.condim, []).append(contact)
  contacts = []
  for dim in sorted(by_dim):
    c = jax.tree_util.tree_map(lambda *x: jp.concatenate(x), *by_dim[dim])
    if limit > -1 and c.geom.shape[0] > limit:
      _, idx = jax.lax.top_k(-c.dist, k=limit)
      c = jax.tree_util.tree_map(lambda x, i=idx: x[i], c)
    contacts.append(c)
  contact = jax.tree_util.tree_map(lambda *x: jp.concatenate(x), *contacts)
  if contact.geom.shape[0] != d._impl.contact.geom.shape[0]:  # pylint: disable=protected-access
    raise ValueError("broadphase: culling changed the number of contact"
                     " slots; keep more boxes or fewer max_contact_points")
  return d.tree_replace({"_impl.contact": contact})


def step(m, d, culls: dict):
  """`mjx.step` (JAX implementation) with `collision` as its collision."""
  integrate = _INTEGRATORS.get(int(m.opt.integrator))
  if integrate is None:
    raise ValueError(f"broadphase: integrator {m.opt.integrator} unsupported")
  for fn in (smooth.kinematics, smooth.com_pos, smooth.camlight,
             smooth.tendon, smooth.crb, smooth.tendon_armature,
             smooth.factor_m):
    d = fn(m, d)
  d = collision(m, d, culls)
  d = constraint.make_constraint(m, d)
  d = smooth.transmission(m, d)
  d = sensor.sensor_pos(m, d)
  d = forward.fwd_velocity(m, d)
  d = sensor.sensor_vel(m, d)
  d = forward.fwd_actuation(m, d)
  d = forward.fwd_acceleration(m, d)
  if d._impl.efc_J.size == 0:  # pylint: disable=protected-access
    d = d.replace(qacc=d.qacc_smooth)
  else:
    d = solver.solve(m, d)
    d = sensor.sensor_acc(m, d)
  return integrate(m, d)
