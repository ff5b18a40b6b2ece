"""Leg forward and inverse kinematics (hip ab/ad, hip pitch, knee), pure JAX.

Per leg, in the trunk frame (x forward, y left, z up, origin at the centre of
the hip ab/ad joints), with the thigh-yaw joint at 0:

  hip ab/ad joint at `hip_pos`, axis +x (angle q1);
  hip pitch joint `l1` fore/aft and `l2_pitch` outward of it, axis +y (q2,
  positive swings the foot backwards);
  knee `thigh` below the hip pitch, axis +y (q3 <= 0: the knee points back);
  toe `shank` below the knee. All lateral offsets add up to `l2` outward.

In the ab/ad-rotated frame the foot is
  x = sx l1 - thigh sin q2 - shank sin(q2 + q3),  y = sy l2,
  z = -thigh cos q2 - shank cos(q2 + q3).

`inverse` is analytic and total: a target outside the workspace is projected
to the nearest reachable point (radially, in the leg plane) and the angles are
clamped to the joint limits, so it never returns NaN and never falls back to a
straight leg (the reference code's bug, unity_reference.md section 4).
"""

import dataclasses

import jax.numpy as jp
import numpy as np

from quadchair import constants

_EPS = 1e-6


@dataclasses.dataclass(frozen=True)
class LegGeometry:
  """Leg dimensions (m) and joint limits (rad), LEGS order FL, FR, RL, RR."""

  hip_pos: np.ndarray  # (4, 3) ab/ad joints in the trunk frame
  l1: float = 0.072  # ab/ad joint -> hip pitch joint, fore/aft
  l2: float = 0.112  # ab/ad axis -> leg plane (toe centre), outward
  thigh: float = 0.40
  shank: float = 0.40
  # (4, 3, 2): [hip, upper1, lower] x [lo, hi]
  limits: np.ndarray = dataclasses.field(default=None)

  @property
  def sign_x(self) -> np.ndarray:
    return np.asarray(constants.LEG_SIGN_X)

  @property
  def sign_y(self) -> np.ndarray:
    return np.asarray(constants.LEG_SIGN_Y)

  @property
  def min_reach(self) -> float:
    """Hip-pitch-to-toe distance at the knee limit (m)."""
    q3 = self.limits[0, 2, 0]
    return float(
        np.sqrt(
            self.thigh**2 + self.shank**2
            + 2 * self.thigh * self.shank * np.cos(q3)
        )
    )

  @property
  def max_reach(self) -> float:
    return self.thigh + self.shank

  @classmethod
  def from_model(cls, mj_model) -> "LegGeometry":
    """Reads the geometry and limits from a compiled MjModel."""
    hip, lim = [], []
    for leg, sx, sy in zip(
        constants.LEGS, constants.LEG_SIGN_X, constants.LEG_SIGN_Y
    ):
      hip.append(mj_model.body(f"{leg}_hip").pos.copy())
      upper1 = mj_model.body(f"{leg}_upper1").pos
      upper2 = mj_model.body(f"{leg}_upper2").pos
      lower = mj_model.body(f"{leg}_lower").pos
      toe = mj_model.body(f"{leg}_toe").pos
      l1 = abs(upper1[0])
      l2 = abs(upper1[1] + upper2[1] + lower[1] + toe[1])
      thigh = -(upper2[2] + lower[2])
      shank = -toe[2]
      lim.append([
          mj_model.joint(f"{leg}_{j}").range.copy()
          for j in ("hip", "upper1", "lower")
      ])
      del sx, sy
    return cls(np.array(hip), l1, l2, thigh, shank, np.array(lim))


def default_geometry() -> LegGeometry:
  """The geometry of models/quadchair/quadchair.xml (tests check they agree)."""
  sx = np.asarray(constants.LEG_SIGN_X)
  sy = np.asarray(constants.LEG_SIGN_Y)
  hip = np.stack([0.248 * sx, 0.144 * sy, np.zeros(4)], axis=-1)
  hip_lim = np.where(
      sy[:, None] > 0, [[-0.7854, 0.4363]], [[-0.4363, 0.7854]]
  )
  upper1 = np.tile([[-1.5708, 3.1416]], (4, 1))
  knee = np.tile([[-2.618, 0.0]], (4, 1))
  return LegGeometry(hip, limits=np.stack([hip_lim, upper1, knee], axis=1))


def forward(q: jp.ndarray, geom: LegGeometry) -> jp.ndarray:
  """Toe centres (..., 4, 3) in the trunk frame for joint angles (..., 4, 3)."""
  q = jp.asarray(q)
  q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
  sx, sy = jp.asarray(geom.sign_x), jp.asarray(geom.sign_y)
  xh = sx * geom.l1 - geom.thigh * jp.sin(q2) - geom.shank * jp.sin(q2 + q3)
  yh = sy * geom.l2 * jp.ones_like(q1)
  zh = -geom.thigh * jp.cos(q2) - geom.shank * jp.cos(q2 + q3)
  c, s = jp.cos(q1), jp.sin(q1)
  local = jp.stack([xh, c * yh - s * zh, s * yh + c * zh], axis=-1)
  return local + jp.asarray(geom.hip_pos, dtype=local.dtype)


def inverse(p: jp.ndarray, geom: LegGeometry):
  """Joint angles for toe targets `p` (..., 4, 3) in the trunk frame.

  Returns:
    q: (..., 4, 3) [hip, upper1, lower] angles within the joint limits.
    reachable: (..., 4) bool, False where the target had to be projected.
  """
  p = jp.asarray(p)
  sx, sy = jp.asarray(geom.sign_x), jp.asarray(geom.sign_y)
  d = p - jp.asarray(geom.hip_pos, dtype=p.dtype)
  dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
  l2 = geom.l2

  # Ab/ad: the toe lies on a circle of radius l2 around the ab/ad axis in its
  # plane; targets inside that circle (r < l2) are pushed out to it.
  r = jp.sqrt(dy**2 + dz**2)
  r_ok = r >= l2 * (1 + 1e-3)
  r_c = jp.maximum(r, l2 * (1 + 1e-3))
  scale = r_c / jp.maximum(r, _EPS)
  dy_c = jp.where(r > _EPS, dy * scale, 0.0)
  dz_c = jp.where(r > _EPS, dz * scale, -r_c)
  yh = sy * l2
  zh = -jp.sqrt(jp.maximum(r_c**2 - l2**2, 0.0))
  q1 = jp.arctan2(dz_c, dy_c) - jp.arctan2(zh, yh)
  q1 = (q1 + jp.pi) % (2 * jp.pi) - jp.pi

  # Sagittal two-link: hip pitch -> toe vector (xs, zh), projected radially
  # into the annulus [min_reach, max_reach].
  xs = dx - sx * geom.l1
  dist = jp.sqrt(xs**2 + zh**2)
  lo, hi = geom.min_reach * (1 + 1e-4), geom.max_reach * (1 - 1e-6)
  dist_c = jp.clip(dist, lo, hi)
  ratio = dist_c / jp.maximum(dist, _EPS)
  xs_c = jp.where(dist > _EPS, xs * ratio, 0.0)
  zs_c = jp.where(dist > _EPS, zh * ratio, -dist_c)
  cos_q3 = (dist_c**2 - geom.thigh**2 - geom.shank**2) / (
      2 * geom.thigh * geom.shank
  )
  q3 = -jp.arccos(jp.clip(cos_q3, -1.0, 1.0))
  a = geom.thigh + geom.shank * jp.cos(q3)
  b = geom.shank * jp.sin(q3)
  q2 = jp.arctan2(-xs_c, -zs_c) - jp.arctan2(b, a)

  q = jp.stack([q1, q2, q3], axis=-1)
  lim = jp.asarray(geom.limits, dtype=q.dtype)
  q_c = jp.clip(q, lim[..., 0], lim[..., 1])
  within = jp.all(jp.abs(q_c - q) < 1e-9, axis=-1)
  reachable = r_ok & (dist >= lo) & (dist <= hi) & within
  return q_c, reachable
