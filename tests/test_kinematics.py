"""Tests of quadchair.kinematics against itself and against the MJCF.

Runs in float32 (the env's precision): IK(FK(q)) meets 1e-5 rad there.
"""

import functools

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

from quadchair import constants
from quadchair import kinematics
from quadchair import posture

GEOM = kinematics.default_geometry()
BATCH = 4096
LIMITS = GEOM.limits  # (4, 3, 2)


@functools.lru_cache(maxsize=None)
def _model():
  return mujoco.MjModel.from_xml_path(str(constants.ROBOT_XML))


@functools.lru_cache(maxsize=None)
def _batched():
  fk = jax.jit(jax.vmap(lambda q: kinematics.forward(q, GEOM)))
  ik = jax.jit(jax.vmap(lambda p: kinematics.inverse(p, GEOM)))
  return fk, ik


def _sagittal(q):
  """Hip-pitch-to-toe vector (x, z) in the leg plane, numpy (..., 4, 2)."""
  q2, q3 = q[..., 1], q[..., 2]
  x = -GEOM.thigh * np.sin(q2) - GEOM.shank * np.sin(q2 + q3)
  z = -GEOM.thigh * np.cos(q2) - GEOM.shank * np.cos(q2 + q3)
  return np.stack([x, z], axis=-1)


def _random_angles(rng, n):
  """Reachable angles: knee in [-149, -10] deg, foot >= 5 cm below the hip.

  The knee stops 1 deg short of its -150 deg limit: the IK keeps a 1e-4
  relative margin above the minimum reach, which moves angles within about
  0.2 deg of the limit.
  """
  out = np.zeros((0, 4, 3))
  while len(out) < n:
    q = np.stack(
        [
            rng.uniform(LIMITS[:, 0, 0], LIMITS[:, 0, 1], (4 * n, 4)),
            rng.uniform(-1.2, 2.6, (4 * n, 4)),
            rng.uniform(np.radians(-149), np.radians(-10), (4 * n, 4)),
        ],
        axis=-1,
    )
    sag = _sagittal(q)
    ok = np.all(sag[..., 1] < -0.05, axis=-1)
    ok &= np.all((q >= LIMITS[..., 0]) & (q <= LIMITS[..., 1]), axis=(-1, -2))
    out = np.concatenate([out, q[ok]])
  return out[:n].astype(np.float32)


def _rot_x(a):
  c, s = np.cos(a), np.sin(a)
  z, o = np.zeros_like(a), np.ones_like(a)
  return np.stack(
      [
          np.stack([o, z, z], -1),
          np.stack([z, c, -s], -1),
          np.stack([z, s, c], -1),
      ],
      -2,
  )


def _pitch_axis_point(q1):
  """Point of the hip pitch axis in the leg plane, trunk frame (..., 4, 3)."""
  local = np.stack(
      [GEOM.sign_x * GEOM.l1, GEOM.sign_y * GEOM.l2, np.zeros(4)], -1
  )
  return GEOM.hip_pos + np.einsum("...ij,...j->...i", _rot_x(q1), local)


def test_geometry_from_model_matches_default():
  got = kinematics.LegGeometry.from_model(_model())
  for field in ("hip_pos", "limits"):
    np.testing.assert_allclose(
        getattr(got, field), getattr(GEOM, field), atol=1e-9
    )
  for field in ("l1", "l2", "thigh", "shank"):
    assert getattr(got, field) == pytest.approx(getattr(GEOM, field), abs=1e-9)


def test_ik_inverts_fk():
  fk, ik = _batched()
  q = _random_angles(np.random.default_rng(0), BATCH)
  q_back, ok = ik(fk(jp.asarray(q)))
  assert q_back.dtype == jp.float32
  assert np.all(ok)
  assert np.max(np.abs(np.asarray(q_back) - q)) < 1e-5


def test_fk_inverts_ik_on_reachable_targets():
  fk, ik = _batched()
  rng = np.random.default_rng(1)
  p = posture.NOMINAL_FEET + rng.uniform(
      [-0.3, -0.1, -0.25], [0.3, 0.1, 0.3], (BATCH, 4, 3)
  )
  q, ok = ik(jp.asarray(p, jp.float32))
  ok = np.asarray(ok)
  assert ok.mean() > 0.9
  err = np.linalg.norm(np.asarray(fk(q)) - p, axis=-1)
  assert np.max(err[ok]) < 1e-5


def _check_projected(q, ok):
  q, ok = np.asarray(q), np.asarray(ok)
  assert np.all(np.isfinite(q))
  assert not np.any(ok)
  assert np.all((q >= LIMITS[..., 0] - 1e-6) & (q <= LIMITS[..., 1] + 1e-6))
  assert not np.any(np.all(np.abs(q) < 1e-3, axis=-1))  # no straight leg


@pytest.mark.parametrize("case", ["too_far", "too_close"])
def test_ik_projects_unreachable_targets_along_the_ray(case):
  """Targets in the leg plane at a random ab/ad angle, beyond the reach:
  the toe lands on the reach limit on the ray from the hip pitch axis."""
  fk, ik = _batched()
  rng = np.random.default_rng(2)
  q1 = rng.uniform(-0.2, 0.2, (BATCH, 4))
  theta = rng.uniform(-1.0, 1.0, (BATCH, 4))  # from straight down
  rho = (
      rng.uniform(0.85, 1.5, (BATCH, 4))
      if case == "too_far"
      else rng.uniform(0.03, 0.19, (BATCH, 4))
  )
  sag = rho[..., None] * np.stack([np.sin(theta), -np.cos(theta)], -1)
  axis = _pitch_axis_point(q1)
  rot = _rot_x(q1)
  p = axis + np.einsum(
      "...ij,...j->...i",
      rot,
      np.stack([sag[..., 0], np.zeros_like(rho), sag[..., 1]], -1),
  )
  q, ok = ik(jp.asarray(p, jp.float32))
  _check_projected(q, ok)
  q = np.asarray(q)
  np.testing.assert_allclose(q[..., 0], q1, atol=1e-5)
  bound = GEOM.max_reach if case == "too_far" else GEOM.min_reach
  toe = np.asarray(fk(jp.asarray(q)))
  expected = axis + bound / rho[..., None] * (p - axis)
  np.testing.assert_allclose(toe, expected, atol=1e-4)


def test_ik_projects_targets_inside_the_abad_circle():
  fk, ik = _batched()
  rng = np.random.default_rng(3)
  r = rng.uniform(0.0, 0.9 * GEOM.l2, (BATCH, 4))
  a = rng.uniform(-np.pi, np.pi, (BATCH, 4))
  d = np.stack(
      [rng.uniform(-0.1, 0.1, (BATCH, 4)), r * np.cos(a), r * np.sin(a)], -1
  )
  q, ok = ik(jp.asarray(GEOM.hip_pos + d, jp.float32))
  _check_projected(q, ok)
  toe = np.asarray(fk(q)) - GEOM.hip_pos
  # Pushed out of the circle, onto the minimum reach of the leg plane.
  assert np.all(np.hypot(toe[..., 1], toe[..., 2]) >= GEOM.l2)
  reach = np.linalg.norm(_sagittal(np.asarray(q)), axis=-1)
  np.testing.assert_allclose(reach, GEOM.min_reach, rtol=1e-3)


def test_fk_matches_mujoco():
  model = _model()
  data = mujoco.MjData(model)
  q = _random_angles(np.random.default_rng(4), 32).astype(np.float64)
  toes = [model.body(f"{leg}_toe").id for leg in constants.LEGS]
  fk = np.asarray(kinematics.forward(jp.asarray(q, jp.float32), GEOM))
  for n in range(len(q)):
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0  # trunk at the origin, identity orientation
    for leg_i, leg in enumerate(constants.LEGS):
      for j, name in enumerate(("hip", "upper1", "lower")):
        data.qpos[model.joint(f"{leg}_{name}").qposadr[0]] = q[n, leg_i, j]
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xpos[toes], fk[n], atol=1e-5)
