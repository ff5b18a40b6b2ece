"""Tests of quadchair.gait: TG shape, phase, blends (figs. 16-19), PMTG."""

import math

import jax
import jax.numpy as jp
import numpy as np
import pytest

from quadchair import gait
from quadchair import posture

PARAMS = gait.GaitParams()
LEFT_LEGS, RIGHT_LEGS = [0, 2], [1, 3]


def _same_phase(phase):
  """(P, 4) phases, every leg at `phase`, to trace each leg's whole path."""
  return jp.asarray(np.tile(np.asarray(phase)[:, None], (1, 4)))


def _body_motion(twist, travel_sign=1.0):
  """Body (v_xy, w_z) a rigid mid-stance would give, per unit phase rate.

  A stance foot is fixed on the ground, so its body-frame velocity is
  -(v + w x p): v = -mean(foot velocity), w = -sum(p x v_foot) / sum |p|^2.
  """
  phase = jp.full((4,), math.pi / 2)
  jac = jax.jacfwd(
      lambda p: gait.blend(p, jp.asarray(twist), travel_sign, PARAMS)
  )(phase)
  v_foot = np.asarray(jp.einsum("lkl->lk", jac))[:, :2]
  p = posture.NOMINAL_FEET[:, :2]
  cross = p[:, 0] * v_foot[:, 1] - p[:, 1] * v_foot[:, 0]
  return -v_foot.mean(0), -cross.sum() / np.sum(p**2)


def test_default_config_gives_default_params():
  params = gait.GaitParams.from_config(gait.default_config())
  assert params == PARAMS
  assert hash(params) == hash(PARAMS)
  assert gait.action_size(params) == 16


@pytest.mark.parametrize("shape", gait.SHAPES)
def test_stance_lift_is_zero_and_swing_apex_is_height(shape):
  params = gait.GaitParams(shape=shape)
  stance = np.linspace(0.0, math.pi, 1000, endpoint=False)
  stride, lift = gait.curve(jp.asarray(stance), params)
  assert np.all(np.asarray(lift) == 0.0)
  np.testing.assert_allclose(stride, 0.2 * np.cos(stance), atol=1e-6)
  # Stance moves the foot from +w/2 to -w/2 (backwards).
  assert stride[0] == pytest.approx(0.2) and stride[-1] < -0.199
  swing = np.linspace(math.pi, 2 * math.pi, 1001)[:-1]
  _, lift = gait.curve(jp.asarray(swing), params)
  assert np.all(np.asarray(lift) >= 0.0)
  assert float(np.max(lift)) == pytest.approx(0.2, abs=1e-6)
  _, apex = gait.curve(jp.asarray(1.5 * math.pi), params)
  assert float(apex) == pytest.approx(0.2, abs=1e-6)


@pytest.mark.parametrize("shape", gait.SHAPES)
def test_tg_is_continuous_over_the_phase_wrap(shape):
  params = gait.GaitParams(shape=shape)
  eps = 1e-4
  before = np.stack(gait.curve(jp.asarray(2 * math.pi - eps), params))
  after = np.stack(gait.curve(jp.asarray(0.0), params))
  np.testing.assert_allclose(before, after, atol=1e-4)
  # Stepping through many wraps never jumps more than the fastest TG speed.
  dt = 0.01
  action = jp.zeros(gait.action_size(params))

  def body(phase, _):
    out = gait.step(phase, action, jp.array([1.0, 0.0]), 1.0, params, dt)
    return out.new_phase, out.targets

  _, targets = jax.lax.scan(body, gait.init_phase(params), None, 300)
  max_speed = (
      2
      * math.pi
      * params.frequency
      * max(0.5 * params.width * params.forward_scale, 1.5 * params.height)
  )
  jumps = np.abs(np.diff(np.asarray(targets), axis=0))
  assert jumps.max() <= max_speed * dt


def test_init_phase_is_trot():
  phase = np.asarray(gait.init_phase(PARAMS))
  np.testing.assert_allclose(phase, [0.0, math.pi, math.pi, 0.0], atol=1e-6)
  # Diagonal pairs FL+RR and FR+RL swing together, half a cycle apart.
  np.testing.assert_array_equal(
      gait.swing_mask(phase), [False, True, True, False]
  )


def test_frequency_sets_the_phase_rate():
  dt = 0.02
  phase = gait.init_phase(PARAMS)
  offsets = np.array([1.0, -1.0, 0.5, 0.0])
  action = jp.concatenate([jp.zeros(12), jp.asarray(offsets)])
  out = gait.step(phase, action, jp.array([1.0, 0.0]), 1.0, PARAMS, dt)
  frequency = PARAMS.frequency + PARAMS.frequency_range * offsets
  np.testing.assert_allclose(out.frequency, frequency, rtol=1e-6)
  rate = np.mod(np.asarray(out.new_phase) - phase, 2 * math.pi) / dt
  np.testing.assert_allclose(rate, 2 * math.pi * frequency, rtol=1e-4)
  # Integrated: doubling the frequency halves the time to the same phase.
  slow = fast = phase
  for _ in range(10):
    slow = gait.advance_phase(slow, 1.0, dt)
  for _ in range(5):
    fast = gait.advance_phase(fast, 2.0, dt)
  np.testing.assert_allclose(slow, fast, atol=1e-5)


def test_fig16_straight():
  phase = np.linspace(0.0, 2 * math.pi, 73)[:-1]
  off = np.asarray(
      gait.blend(_same_phase(phase), jp.array([1.0, 0.0]), 1.0, PARAMS)
  )
  _, lift = gait.curve(jp.asarray(phase), PARAMS)
  np.testing.assert_allclose(
      off[..., 0], 0.75 * 0.2 * np.cos(phase)[:, None] * np.ones(4), atol=1e-6
  )
  np.testing.assert_array_equal(off[..., 1], 0.0)
  np.testing.assert_array_equal(
      off[..., 2], np.broadcast_to(np.asarray(lift)[:, None], (72, 4))
  )
  v, w = _body_motion((1.0, 0.0))
  assert v[0] > 0 and abs(v[1]) < 1e-6 and abs(w) < 1e-6


def test_fig17_backward_reverses_the_stride():
  phase = _same_phase(np.linspace(0.0, 2 * math.pi, 73)[:-1])
  fwd = np.asarray(gait.blend(phase, jp.array([1.0, 0.0]), 1.0, PARAMS))
  back = np.asarray(gait.blend(phase, jp.array([-1.0, 0.0]), 1.0, PARAMS))
  np.testing.assert_allclose(back[..., :2], -fwd[..., :2], atol=1e-7)
  np.testing.assert_array_equal(back[..., 2], fwd[..., 2])
  v, w = _body_motion((-1.0, 0.0))
  assert v[0] < 0 and abs(w) < 1e-6


@pytest.mark.parametrize("lateral, turn", [(0.5, 1.0), (-0.5, -1.0)])
def test_fig18_half_speed_rotation(lateral, turn):
  """Our (0, 0.5) turns left (CCW); the paper's 'right (0.5)' is (0, -0.5)."""
  phase = _same_phase(np.linspace(0.0, 2 * math.pi, 73)[:-1])
  half = np.asarray(gait.blend(phase, jp.array([0.0, lateral]), 1.0, PARAMS))
  full = np.asarray(
      gait.blend(phase, jp.array([0.0, 2 * lateral]), 1.0, PARAMS)
  )
  np.testing.assert_allclose(half[..., :2], 0.5 * full[..., :2], atol=1e-7)
  np.testing.assert_array_equal(half[..., 2], full[..., 2])
  # Strides along the 45-degree tangents, amplitude 0.375 * 0.5 * w / 2.
  stride = 0.375 * lateral * 0.2 * np.cos(np.asarray(phase))
  np.testing.assert_allclose(
      half[..., :2], stride[..., None] * gait.ROTATION_DIRECTIONS, atol=1e-6
  )
  v, w = _body_motion((0.0, lateral))
  assert np.all(np.abs(v) < 1e-6) and np.sign(w) == turn
  _, w_back = _body_motion((0.0, lateral), travel_sign=-1.0)
  assert w_back == pytest.approx(-w)


@pytest.mark.parametrize("lateral, turn", [(-0.5, -1.0), (0.5, 1.0)])
def test_fig19_diagonal(lateral, turn):
  """Paper 'diagonal right (0.5, 0.5)' = our (0.5, -0.5): left legs stride
  longer, the body moves forward and turns right; (0.5, 0.5) mirrors it."""
  phase = _same_phase(np.linspace(0.0, 2 * math.pi, 73)[:-1])
  off = np.asarray(gait.blend(phase, jp.array([0.5, lateral]), 1.0, PARAMS))
  amp = np.linalg.norm(off[..., :2], axis=-1).max(0)
  long_legs, short_legs = (
      (LEFT_LEGS, RIGHT_LEGS) if lateral < 0 else (RIGHT_LEGS, LEFT_LEGS)
  )
  assert np.all(amp[long_legs] > 1.5 * amp[short_legs].max())
  straight, rotational = gait.tg_sets(phase, PARAMS)
  expected = 0.75 * 0.5 * straight + 0.375 * lateral * rotational
  np.testing.assert_allclose(off[..., :2], expected[..., :2], atol=1e-6)
  np.testing.assert_array_equal(off[..., 2], np.asarray(straight[..., 2]))
  v, w = _body_motion((0.5, lateral))
  assert v[0] > 0 and np.sign(w) == turn


def test_descent_turns_the_rear_towards_the_goal():
  """Walking backwards, a goal behind-left (l > 0) needs a clockwise turn."""
  v, w = _body_motion((-0.99, 0.14), travel_sign=-1.0)
  assert v[0] < 0 and w < 0


@pytest.mark.parametrize(
    "mode, size", [("off", 12), ("shared", 13), ("per_leg", 16)]
)
def test_decode_action_layout(mode, size):
  params = gait.GaitParams(frequency_mode=mode)
  assert gait.action_size(params) == size
  action = np.zeros((2, size))
  action[0, :12] = np.arange(12) / 12.0  # leg-major x, y, z
  action[1, :12] = 3.0  # clipped to 1
  action[0, 12:] = [0.5, -1.0, 2.0, 0.0][: size - 12]
  freq, res = gait.decode_action(jp.asarray(action), params)
  assert freq.shape == (2, 4) and res.shape == (2, 4, 3)
  np.testing.assert_allclose(
      res[0], 0.1 * np.arange(12).reshape(4, 3) / 12.0, atol=1e-7
  )
  np.testing.assert_allclose(res[1], 0.1, atol=1e-7)
  expected = {
      "off": [1.5] * 4,
      "shared": [1.75] * 4,
      "per_leg": [1.75, 1.0, 2.0, 1.5],
  }[mode]
  np.testing.assert_allclose(freq[0], expected, atol=1e-6)
  np.testing.assert_allclose(freq[1], 1.5, atol=1e-6)


def test_decode_action_rejects_wrong_length():
  with pytest.raises(ValueError, match="needs 16"):
    gait.decode_action(jp.zeros(12), PARAMS)


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("width", -0.1, "width"),
        ("height", -0.2, "height"),
        ("frequency", -1.5, "frequency"),
        ("frequency", 0.0, "positive"),
        ("shape", "square", "shape"),
        ("frequency_mode", "fast", "frequency_mode"),
        ("frequency_range", 1.5, "below"),
        ("frequency_range", 3.0, "below"),
        ("residual_scale", -0.1, "residual_scale"),
        ("phase_offsets", (0.0, 1.0, 2.0), "one per leg"),
        ("width", float("nan"), "finite"),
    ],
)
def test_bad_config_raises(field, value, match):
  config = gait.default_config()
  config[field] = value
  with pytest.raises(ValueError, match=match) as info:
    gait.GaitParams.from_config(config)
  assert "\n" not in str(info.value)


def test_step_targets_jit_and_vmap():
  batch = 64
  key = jax.random.PRNGKey(0)
  k1, k2, k3 = jax.random.split(key, 3)
  phase = jax.random.uniform(k1, (batch, 4), maxval=2 * math.pi)
  action = jax.random.uniform(k2, (batch, 16), minval=-1.5, maxval=1.5)
  twist = jax.random.normal(k3, (batch, 2))
  sign = jp.where(jp.arange(batch) % 2 == 0, 1.0, -1.0)
  fn = jax.jit(jax.vmap(lambda p, a, t, s: gait.step(p, a, t, s, PARAMS, 0.02)))
  out = fn(phase, action, twist, sign)
  direct = gait.step(phase, action, twist, sign, PARAMS, 0.02)
  for a, b in zip(out, direct):
    np.testing.assert_allclose(a, b, atol=1e-6)
  np.testing.assert_allclose(
      out.targets,
      posture.NOMINAL_FEET + out.tg_offset + out.residuals,
      atol=1e-6,
  )
  assert np.all(np.abs(out.residuals) <= 0.1 + 1e-7)
  assert out.new_phase.shape == (batch, 4)
  assert np.all((out.new_phase >= 0) & (out.new_phase < 2 * math.pi))


def test_phase_features_and_swing_mask():
  phase = jp.array([[0.0, math.pi / 2, math.pi, 1.5 * math.pi]])
  feats = np.asarray(gait.phase_features(phase))
  assert feats.shape == (1, 8)
  np.testing.assert_allclose(feats[0], [0, 1, 1, 0, 0, -1, -1, 0], atol=1e-6)
  np.testing.assert_array_equal(
      gait.swing_mask(phase), [[False, False, True, True]]
  )
