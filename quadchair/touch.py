"""Geometric contact checks that end an episode, shared by MJX and CPU.

The trunk, chair and passenger do not take part in the contact solver (only
toes, wheels and shanks do, which keeps MJX fast); whether they touch the
stairs, the floor or a wall is checked geometrically instead. Each such geom
is covered by sample spheres (box corners, capsule end and mid points,
sphere centres); a sphere touching a scene box (signed distance below its
radius) or the floor counts. Legs count only against walls: feet on treads
are the point. The same function runs in the MJX env and in the CPU
evaluator on the same geometry.
"""

from typing import NamedTuple

import jax.numpy as jp
import mujoco
import numpy as np

from quadchair import stairs

_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)


class Samples(NamedTuple):
  """Sample spheres fixed to geoms: geom id, local centre, radius."""

  geom: np.ndarray  # (P,)
  local: np.ndarray  # (P, 3)
  radius: np.ndarray  # (P,)


def samples_for(model: mujoco.MjModel, geoms) -> Samples:
  """Covers each geom by a few spheres in its own frame."""
  gid, local, radius = [], [], []
  for g in geoms:
    t, size = int(model.geom_type[g]), model.geom_size[g]
    if t == _BOX:
      pts = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * size
      r = np.zeros(len(pts))
    elif t in (_CAPSULE, _CYLINDER):
      pts = np.array([[0, 0, -size[1]], [0, 0, 0], [0, 0, size[1]]])
      r = np.full(3, size[0])
    elif t == _SPHERE:
      pts, r = np.zeros((1, 3)), np.full(1, size[0])
    else:
      raise ValueError(f"touch samples: unsupported geom type {t}")
    gid += [g] * len(pts)
    local.append(pts)
    radius.append(r)
  return Samples(np.array(gid), np.concatenate(local), np.concatenate(radius))


class BoxSet(NamedTuple):
  """Scene boxes: half sizes and yaw are fixed, centres move with the riser."""

  half: np.ndarray  # (B, 3)
  cos: np.ndarray  # (B,)
  sin: np.ndarray  # (B,)


def box_set(boxes) -> BoxSet:
  return BoxSet(
      np.array([b.half_size for b in boxes]),
      np.cos([b.yaw for b in boxes]),
      np.sin([b.yaw for b in boxes]),
  )


def wall_centers(built: stairs.StairScene) -> np.ndarray:
  return np.array([b.center(built.spec.riser) for b in built.wall_boxes])


def world_points(s: Samples, geom_xpos, geom_xmat):
  """(P, 3) sample centres in the world from the geoms' poses."""
  pos = geom_xpos[s.geom]
  mat = geom_xmat[s.geom].reshape(-1, 3, 3)
  return pos + jp.einsum("pij,pj->pi", mat, s.local)


def box_distance(points, centers, boxes: BoxSet):
  """(P, B) signed distance from points to oriented boxes (m)."""
  d = points[:, None, :] - centers[None, :, :]
  c, s = jp.asarray(boxes.cos), jp.asarray(boxes.sin)
  lx = c * d[..., 0] + s * d[..., 1]
  ly = -s * d[..., 0] + c * d[..., 1]
  q = jp.abs(jp.stack([lx, ly, d[..., 2]], axis=-1)) - boxes.half
  outside = jp.linalg.norm(jp.maximum(q, 0.0), axis=-1)
  inside = jp.minimum(jp.max(q, axis=-1), 0.0)
  return outside + inside


def touching(points, radius, centers, boxes: BoxSet, floor: bool):
  """True if any sample sphere touches a box (or the floor plane z = 0)."""
  hit = jp.zeros((), bool)
  if centers.shape[0]:
    dist = box_distance(points, centers, boxes)
    hit = jp.any(dist < radius[:, None])
  if floor:
    hit = hit | jp.any(points[:, 2] < radius)
  return hit
