"""quadchair.broadphase: the variant's MJX contacts against nearby boxes.

Its `keep` counts every box a collider can reach, and its step equals
`mjx.step` on states that stand, step and straddle stair edges.
"""

import jax
import mujoco
from mujoco import mjx
import numpy as np
import pytest

from quadchair import broadphase
from quadchair import chair
from quadchair import constants
from quadchair import variant


def _variant(scene_name="stairs"):
  model, _ = variant.load(scene_name, "ascent", chair.default_config(),
                          sensors="none")
  return model


def _surface(m, d, xy) -> float:
  """Height (m) of the scene under plan point `xy`."""
  group = np.array([int(g == constants.SCENE_GEOM_GROUP) for g in range(6)],
                   np.uint8)
  geom = np.zeros(1, np.int32)
  top = 5.0
  dist = mujoco.mj_ray(m, d, np.array([xy[0], xy[1], top]),
                       np.array([0.0, 0.0, -1.0]), group, 1, -1, geom)
  return top - dist


def _states(m, xs, yaws, settle=(10, 30, 60)):
  """States of the PD-held robot dropped 2 cm onto the scene at each (x,
  yaw) along the stairs' axis (trunk height from the surface under it, so
  on the stairs some feet start inside a higher tread: deep contacts on
  treads and edges), after each of `settle` physics steps."""
  out = []
  d = mujoco.MjData(m)
  for x, yaw in zip(xs, yaws):
    mujoco.mj_resetDataKeyframe(m, d, 0)
    stand = d.qpos[2] - _surface(m, d, d.qpos[:2])
    d.qpos[0] = x
    d.qpos[2] = _surface(m, d, d.qpos[:2]) + stand + 0.02
    d.qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    for i in range(max(settle) + 1):
      if i in settle:
        out.append(_state_only(m, d))
      mujoco.mj_step(m, d)
  return out


def _state_only(m, d):
  """A fresh MjData with `d`'s state (put_data takes no more contacts than
  MJX has slots; C MuJoCo may have found more)."""
  s = mujoco.MjData(m)
  for name in ("qpos", "qvel", "ctrl", "act", "mocap_pos", "qacc_warmstart"):
    getattr(s, name)[:] = getattr(d, name)
  return s


def test_keep_covers_every_box_a_collider_reaches():
  m = _variant()
  culls = broadphase.plan(m)
  keeps = {tuple(int(t) for t in k.types): c.keep for k, c in culls.items()}
  box = int(mujoco.mjtGeom.mjGEOM_BOX)
  # 0.3 m treads: a toe or wheel (0.1 m) reaches 2 boxes, a shank 3.
  assert keeps == {(int(mujoco.mjtGeom.mjGEOM_SPHERE), box): 2,
                   (int(mujoco.mjtGeom.mjGEOM_CAPSULE), box): 3}
  rng = np.random.default_rng(0)
  for c in culls.values():  # brute force at random plan points
    centre, axes, half = broadphase.footprints(m, c.boxes)
    pts = rng.uniform([-1.0, -1.2], [4.0, 1.2], (20000, 2))
    for r in c.reach:
      local = np.abs(np.einsum("pbj,bji->pbi", pts[:, None] - centre, axes))
      gap = np.linalg.norm(np.maximum(local - half, 0.0), axis=-1)
      assert (gap <= r).sum(1).max() <= c.keep


def test_other_scenes_keep_more_where_boxes_meet():
  for name in ("l_shaped", "spiral"):
    m = _variant(name)
    for c in broadphase.plan(m).values():
      assert 2 <= c.keep <= len(c.boxes)


@pytest.mark.slow
def test_step_equals_mjx_step_on_the_stairs():
  m = _variant()
  xs = np.linspace(-0.6, 3.2, 20)
  yaws = np.radians(np.tile([0.0, 12.0, -25.0, 40.0], 5))
  datas = _states(m, xs, yaws)
  mx = mjx.put_model(m)
  dx = jax.tree_util.tree_map(
      lambda *x: np.stack(x), *[mjx.put_data(m, d) for d in datas])
  culls = broadphase.plan(m)
  ref = jax.jit(jax.vmap(lambda d: mjx.step(mx, d)))(dx)
  new = jax.jit(jax.vmap(lambda d: broadphase.step(mx, d, culls)))(dx)
  contact = ref._impl.contact  # pylint: disable=protected-access
  boxes = np.concatenate([c.boxes for c in culls.values()])
  on_box = np.isin(np.asarray(contact.geom), boxes).any(-1) & (
      np.asarray(contact.dist) < 0)
  assert on_box.any(1).mean() > 0.5  # most states touch stair boxes
  for field in ("qpos", "qvel", "qacc"):
    a, b = np.asarray(getattr(ref, field)), np.asarray(getattr(new, field))
    np.testing.assert_allclose(b, a, rtol=1e-6, atol=1e-6, err_msg=field)
  force = lambda d: np.sort(np.asarray(d._impl.efc_force), axis=1)  # pylint: disable=protected-access
  np.testing.assert_allclose(force(new), force(ref), atol=1e-3)
