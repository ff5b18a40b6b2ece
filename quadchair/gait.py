"""Sine trajectory generators (TG) and PMTG, pure JAX.

Each leg runs one TG (seed paper eqs. (1)-(3)): with phase phi in [0, 2 pi),

  stride x = (w / 2) cos(phi),
  lift   z = 0 in stance (0 <= phi < pi), h sin(phi - pi) in swing.

Stance moves the foot from +w/2 to -w/2, backwards relative to the body, so
the body moves forwards. The phase is integrated per control step,
phi <- (phi + 2 pi (f + f_offset) dt) mod 2 pi, rather than read from the
absolute time as the reference code does, so a modulated frequency changes the
phase rate without making the phase jump.

Two TG sets (paper section 5.3) turn the scalar curve into body-frame feet
offsets: the straight set strides along body +x; the rotational set strides
along the counter-clockwise tangent (seen from above) at each hip, (-sy, sx) /
sqrt(2) for the hip at signs (sx, sy). A twist (f, l), the navigation
direction in the body frame (forward, LEFT), blends them:

  offset_xy = forward_scale f S_xy + rotation_scale (s l) R_xy,
  offset_z  = the full straight-set lift,

with travel sign s = +1 walking forwards and -1 walking backwards (descent),
where the reference flips the rotational set (unity_reference.md 3.3). The
reference's rotational set turns clockwise because its lateral axis points
right; ours points left, so a goal to the left (l > 0) turns the robot left.
The paper's figures 16-19 give the twist as (forward, RIGHT); a paper twist
(a, b) is our (a, -b):

  fig. 16 straight (1, 0)          -> (1, 0)
  fig. 17 backward (-1, 0)         -> (-1, 0)
  fig. 18 right, half speed (0, .5) -> (0, -0.5)  ((0, 0.5) turns left)
  fig. 19 diagonal right (.5, .5)  -> (0.5, -0.5) ((0.5, 0.5) is left)

PMTG (paper figures 11-12): the policy action in [-1, 1] holds 12 foot
residuals (leg-major, body x y z, times residual_scale m) followed by 0, 1
or 4 frequency offsets (times frequency_range Hz) for frequency_mode 'off'
(the authors' code: the frequency never changes), 'shared' (one for all legs)
or 'per_leg' (the default, the paper's figure 12: modulating each leg's TG
frequency lets the policy slow a leg's swing on a riser while the others keep
the rhythm).
"""

import dataclasses
import math
from typing import NamedTuple

import jax.numpy as jp
import ml_collections
import numpy as np

from quadchair import constants
from quadchair import posture

SHAPES = ("sine", "spline")
FREQUENCY_MODES = ("off", "shared", "per_leg")
NUM_RESIDUALS = 12  # 4 legs x (x, y, z)
_NUM_FREQUENCY_OFFSETS = {"off": 0, "shared": 1, "per_leg": 4}
_TWO_PI = 2.0 * math.pi

# Unit stride directions (body x, y) of the two sets, LEGS order.
_SX = np.asarray(constants.LEG_SIGN_X)
_SY = np.asarray(constants.LEG_SIGN_Y)
STRAIGHT_DIRECTIONS = np.tile([[1.0, 0.0]], (4, 1))
ROTATION_DIRECTIONS = np.stack([-_SY, _SX], axis=-1) / math.sqrt(2.0)


def default_config() -> ml_collections.ConfigDict:
  """The reference TG (unity_reference.md 3) with per-leg frequency PMTG."""
  config = ml_collections.ConfigDict()
  config.frequency = 1.5  # Hz
  config.width = 0.4  # m, full stride of one set before blending
  config.height = 0.2  # m, swing apex
  config.forward_scale = 0.75  # straight-set gain, J_y = 0.75 cos a
  config.rotation_scale = 0.375  # rotational-set gain, J_x = 0.375 sin a
  config.phase_offsets = (0.0, math.pi, math.pi, 0.0)  # rad, trot
  config.shape = "sine"
  config.frequency_mode = "per_leg"
  config.frequency_range = 0.5  # Hz, largest |frequency offset|
  config.residual_scale = 0.1  # m per axis
  return config


@dataclasses.dataclass(frozen=True)
class GaitParams:
  """Validated TG and PMTG settings; plain floats, so hashable (jit static)."""

  frequency: float = 1.5
  width: float = 0.4
  height: float = 0.2
  forward_scale: float = 0.75
  rotation_scale: float = 0.375
  phase_offsets: tuple[float, ...] = (0.0, math.pi, math.pi, 0.0)
  shape: str = "sine"
  frequency_mode: str = "per_leg"
  frequency_range: float = 0.5
  residual_scale: float = 0.1

  def __post_init__(self):
    for name in (
        "frequency",
        "width",
        "height",
        "forward_scale",
        "rotation_scale",
        "frequency_range",
        "residual_scale",
    ):
      value = getattr(self, name)
      if not math.isfinite(value) or value < 0:
        raise ValueError(f"gait {name}={value}: use a finite value >= 0")
    if self.frequency == 0:
      raise ValueError("gait frequency=0 Hz: use a positive frequency")
    if len(self.phase_offsets) != len(constants.LEGS):
      raise ValueError(
          f"gait phase_offsets has {len(self.phase_offsets)} entries: give"
          " one per leg (FL, FR, RL, RR)"
      )
    if self.shape not in SHAPES:
      raise ValueError(
          f"gait shape={self.shape!r}: use one of {', '.join(SHAPES)}"
      )
    if self.frequency_mode not in FREQUENCY_MODES:
      raise ValueError(
          f"gait frequency_mode={self.frequency_mode!r}: use one of"
          f" {', '.join(FREQUENCY_MODES)}"
      )
    if self.frequency_range >= self.frequency:
      raise ValueError(
          f"gait frequency_range={self.frequency_range} Hz must stay below"
          f" frequency={self.frequency} Hz so the TG never stops or reverses"
      )

  @classmethod
  def from_config(cls, config: ml_collections.ConfigDict) -> "GaitParams":
    """Builds validated params from a `default_config()`-like ConfigDict."""
    return cls(
        frequency=float(config.frequency),
        width=float(config.width),
        height=float(config.height),
        forward_scale=float(config.forward_scale),
        rotation_scale=float(config.rotation_scale),
        phase_offsets=tuple(float(p) for p in config.phase_offsets),
        shape=str(config.shape),
        frequency_mode=str(config.frequency_mode),
        frequency_range=float(config.frequency_range),
        residual_scale=float(config.residual_scale),
    )


class GaitStep(NamedTuple):
  """One PMTG step; leading dims follow the inputs."""

  new_phase: jp.ndarray  # (..., 4) rad
  tg_offset: jp.ndarray  # (..., 4, 3) m, blended TG output
  residuals: jp.ndarray  # (..., 4, 3) m, policy corrections
  targets: jp.ndarray  # (..., 4, 3) m, feet targets in the body frame
  frequency: jp.ndarray  # (..., 4) Hz


def action_size(params: GaitParams) -> int:
  """Policy action length: 12 residuals + 0, 1 or 4 frequency offsets."""
  return NUM_RESIDUALS + _NUM_FREQUENCY_OFFSETS[params.frequency_mode]


def init_phase(params: GaitParams) -> jp.ndarray:
  """(4,) initial phases (rad): the trot offsets."""
  return jp.asarray(params.phase_offsets, dtype=jp.float32)


def advance_phase(phase, frequency, dt: float) -> jp.ndarray:
  """Integrates the phase (rad) over `dt` s at `frequency` Hz, mod 2 pi."""
  return jp.mod(jp.asarray(phase) + _TWO_PI * frequency * dt, _TWO_PI)


def swing_mask(phase) -> jp.ndarray:
  """True where a leg swings (pi <= phi < 2 pi), False in stance."""
  return jp.mod(jp.asarray(phase), _TWO_PI) >= math.pi


def phase_features(phase) -> jp.ndarray:
  """(..., 8) observation features: [sin phi, cos phi] per leg, leg-major."""
  phase = jp.asarray(phase)
  feats = jp.stack([jp.sin(phase), jp.cos(phase)], axis=-1)
  return feats.reshape(phase.shape[:-1] + (2 * phase.shape[-1],))


def curve(phase, params: GaitParams):
  """Scalar TG curve: stride x (m) along the set's axis and lift z (m)."""
  phase = jp.mod(jp.asarray(phase), _TWO_PI)
  stride = 0.5 * params.width * jp.cos(phase)
  swing = phase >= math.pi
  if params.shape == "sine":
    lift = params.height * jp.sin(phase - math.pi)
  else:  # spline (unity_reference.md 3.2): cubic up, cubic down.
    k = 2.0 * (phase - math.pi) / math.pi
    up = -2.0 * k**3 + 3.0 * k**2
    down = 2.0 * k**3 - 9.0 * k**2 + 12.0 * k - 4.0
    lift = params.height * jp.where(k < 1.0, up, down)
  # max(., 0) removes the rounding below zero at phi -> 2 pi.
  return stride, jp.where(swing, jp.maximum(lift, 0.0), 0.0)


def tg_sets(phase, params: GaitParams):
  """The straight and rotational sets' offsets, each (..., 4, 3) m."""
  stride, lift = curve(phase, params)

  def orient(directions):
    xy = stride[..., None] * jp.asarray(directions, dtype=stride.dtype)
    return jp.concatenate([xy, lift[..., None]], axis=-1)

  return orient(STRAIGHT_DIRECTIONS), orient(ROTATION_DIRECTIONS)


def blend(phase, twist, travel_sign, params: GaitParams) -> jp.ndarray:
  """(..., 4, 3) TG offset (m) for body-frame twist (forward, left).

  travel_sign is +1 walking forwards, -1 walking backwards (it flips the
  rotational set so a backwards walk still turns its rear towards the goal).
  The lift is always the full straight-set lift.
  """
  stride, lift = curve(phase, params)
  twist = jp.asarray(twist)
  sign = jp.asarray(travel_sign, dtype=twist.dtype)[..., None, None]
  forward = params.forward_scale * twist[..., 0, None, None]
  rotation = params.rotation_scale * sign * twist[..., 1, None, None]
  directions = forward * STRAIGHT_DIRECTIONS + rotation * ROTATION_DIRECTIONS
  xy = stride[..., None] * directions
  lead = jp.broadcast_shapes(xy.shape[:-1], lift.shape)
  xy = jp.broadcast_to(xy, lead + (2,))
  return jp.concatenate([xy, jp.broadcast_to(lift, lead)[..., None]], axis=-1)


def decode_action(action, params: GaitParams):
  """Clips `action` to [-1, 1] and splits it into PMTG commands.

  Returns:
    frequency: (..., 4) Hz, frequency + frequency_range * offset.
    residuals: (..., 4, 3) m, residual_scale * the first 12 entries.
  """
  action = jp.asarray(action)
  if action.shape[-1] != action_size(params):
    raise ValueError(
        f"action has {action.shape[-1]} entries; frequency_mode"
        f" {params.frequency_mode!r} needs {action_size(params)}"
    )
  action = jp.clip(action, -1.0, 1.0)
  batch = action.shape[:-1]
  residuals = params.residual_scale * action[..., :NUM_RESIDUALS].reshape(
      batch + (4, 3)
  )
  offsets = action[..., NUM_RESIDUALS:]
  if params.frequency_mode == "off":
    offsets = jp.zeros(batch + (1,), action.dtype)
  frequency = params.frequency + params.frequency_range * offsets
  return jp.broadcast_to(frequency, batch + (4,)), residuals


def step(
    phase, action, twist, travel_sign, params: GaitParams, dt: float
) -> GaitStep:
  """Advances the TGs by `dt` s and returns the feet targets.

  The TG is evaluated at the new phase, the one the PD controller should
  reach by the end of the step. targets = NOMINAL_FEET + tg_offset +
  residuals, in the body frame.
  """
  frequency, residuals = decode_action(action, params)
  new_phase = advance_phase(phase, frequency, dt)
  tg_offset = blend(new_phase, twist, travel_sign, params)
  base = jp.asarray(posture.NOMINAL_FEET, dtype=tg_offset.dtype)
  return GaitStep(
      new_phase=new_phase,
      tg_offset=tg_offset,
      residuals=residuals,
      targets=base + tg_offset + residuals,
      frequency=frequency,
  )
