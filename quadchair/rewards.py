"""Reward terms: the paper's five (section 6.2) and optional named shaping.

The paper's reward is r = r_g + r_lv + r_av + r_b + r_fd. We implement the
paper's meaning, not the authors' code (unity_reference.md 6 and 12):

  r_lv uses the horizontal trunk velocity along the navigation direction
    (the code used the vertical velocity), v_pr = v_xy . c_hat;
  r_av uses the yaw rate towards the navigation direction, w_pr = w_z w_T
    with w_T the wrapped heading error (the code's sign was flipped and its
    angle unwrapped);
  r_b = exp(-1.5 v0^2) + exp(-1.5 |w_xy|^2), v0 the horizontal velocity
    across the navigation direction and w_xy the roll/pitch rates (the code
    mixed in the vertical velocity and did not square |w_xy|).

The paper credits the dense terms once per 0.1 s decision. At other control
rates they are multiplied by ctrl_dt / 0.1, so an episode's sum means the same
thing at any rate; goal and fall are one-off.

Shaping terms beyond the paper are named, scaled from config and zero in the
"paper" preset. `comfort` (issue 18) is the square of the seat's ISO 2631-1
Wk-weighted vertical acceleration, estimated per decision: a second
difference of the seat's position (`seat_vertical_acc`) through the
streaming Wk filter (`comfort.wk_filter_step`); its mean over an episode
is the square of a seat a_w z, 0.86-0.92 of the one the evaluator measures
offline on the open-loop gaits (experiments/comfort_reward/README.md).
"""

import jax.numpy as jp
import ml_collections

PAPER_TERMS = ("goal", "lin_vel", "ang_vel", "base_motion", "fall")
SHAPING_TERMS = ("progress", "seat_level", "action_rate", "foot_slip",
                 "upright", "touch", "comfort")
PAPER_DECISION_DT = 0.1  # s, the paper's decision period


def default_config(preset: str = "paper") -> ml_collections.ConfigDict:
  """Reward config; `preset` is "paper" or "shaped"."""
  c = ml_collections.ConfigDict()
  c.preset = preset
  c.goal = 10000.0  # g
  c.fall = -1000.0  # f
  c.velocity_threshold = 0.6  # m/s and rad/s, both tracking terms
  c.lin_vel_coef = 2.0
  c.ang_vel_coef = 1.5
  c.base_motion_coef = 1.5
  c.max_yaw_command = 1.0  # rad/s, |w_T| cap
  scales = ml_collections.ConfigDict()
  for term in PAPER_TERMS:
    scales[term] = 1.0
  shaped = preset == "shaped"
  scales.progress = 20.0 if shaped else 0.0  # per m of geodesic progress
  scales.seat_level = -2.0 if shaped else 0.0  # per rad^2 s
  scales.action_rate = -0.05 if shaped else 0.0  # per unit^2 s
  scales.foot_slip = -2.0 if shaped else 0.0  # per (m/s)^2 s, stance feet
  scales.upright = -2.0 if shaped else 0.0  # per rad^2 s, see upright_free
  # per second of a trunk/chair/passenger (or leg-wall) touch; the training
  # presets use it where they let touches go on instead of ending episodes.
  scales.touch = 0.0
  # per (m/s^2)^2 s of Wk-weighted seat vertical acceleration; zero in both
  # presets (a training preset sets it, see
  # experiments/comfort_reward/README.md).
  scales.comfort = 0.0
  c.scales = scales
  # Trunk pitch (rad) the upright term leaves free: stairs need the trunk to
  # pitch with the flight (22 deg on the paper's stair); roll is never free.
  c.upright_free_pitch = 0.0
  return c


def check(c) -> None:
  if c.preset not in ("paper", "shaped"):
    raise ValueError(
        f"unknown reward preset {c.preset!r}: use 'paper' or 'shaped'"
    )
  if c.scales.touch > 0:
    raise ValueError(
        f"reward.scales.touch={c.scales.touch}: a touch is penalised, use a"
        " value <= 0"
    )
  if c.scales.comfort > 0:
    raise ValueError(
        f"reward.scales.comfort={c.scales.comfort}: seat vibration is"
        " penalised, use a value <= 0"
    )
  if not 0 <= c.upright_free_pitch < 1.5:
    raise ValueError(
        f"reward.upright_free_pitch={c.upright_free_pitch} rad: use"
        " [0, 1.5)"
    )


def wrap_angle(a):
  return (a + jp.pi) % (2 * jp.pi) - jp.pi


def tracking(x, threshold, coef):
  """1 at or above the threshold, exp(-coef (x - threshold)^2) below."""
  return jp.where(x >= threshold, 1.0, jp.exp(-coef * (x - threshold) ** 2))


def arrival_speed(v, target, coef, scale):
  """`tracking(v, target, coef)`, and where the arrival fade `scale` < 1
  also a penalty on speed above the faded target: exp(-coef (1 - scale)
  (v - target)^2), which is 1 at scale 1 (the paper's term) and asks the
  chair to stand at scale 0."""
  over = jp.exp(-coef * (1.0 - scale) * (v - target) ** 2)
  return jp.where(v > target, over, tracking(v, target, coef))


def paper_terms(c, lin_vel, ang_vel, nav_dir, heading_error, reached, fell,
                speed_scale=1.0):
  """The paper's five terms (unscaled, dense terms per 0.1 s decision).

  Args:
    c: reward config.
    lin_vel: (3,) trunk velocity, world (m/s).
    ang_vel: (3,) trunk angular velocity, world (rad/s).
    nav_dir: (2,) unit navigation direction, world xy.
    heading_error: rad from the travel axis to the navigation direction.
    reached, fell: bool, goal reached / fell this step.
    speed_scale: the arrival fade in [0, 1] (`quadchair.arrival`): r_lv's
      speed threshold fades with the TG near the goal, and speed above it is
      penalised there (1 everywhere else: the paper's term).
  """
  v_xy = lin_vel[:2]
  v_pr = jp.dot(v_xy, nav_dir)
  v0 = jp.linalg.norm(v_xy - v_pr * nav_dir)
  w_target = jp.clip(
      wrap_angle(heading_error), -c.max_yaw_command, c.max_yaw_command
  )
  w_pr = ang_vel[2] * w_target
  return {
      "goal": jp.where(reached, c.goal, 0.0),
      "lin_vel": arrival_speed(v_pr, c.velocity_threshold * speed_scale,
                               c.lin_vel_coef, speed_scale),
      "ang_vel": tracking(w_pr, c.velocity_threshold, c.ang_vel_coef),
      "base_motion": jp.exp(-c.base_motion_coef * v0**2)
      + jp.exp(-c.base_motion_coef * jp.sum(ang_vel[:2] ** 2)),
      "fall": jp.where(fell, c.fall, 0.0),
  }


def upright(pitch, roll, free_pitch):
  """Squared trunk attitude error (rad^2): roll, plus pitch beyond
  +-free_pitch."""
  excess = jp.maximum(jp.abs(pitch) - free_pitch, 0.0)
  return roll**2 + excess**2


def seat_vertical_acc(pos, history, up, dt, valid):
  """Seat acceleration (m/s^2) along the seat's `up` axis, gravity-free.

  The second difference (p_k - 2 p_{k-1} + p_{k-2}) / dt^2 is the seat's
  own acceleration averaged with a triangular window over the last two
  decisions (a sinc^2 low-pass: -0.7 dB at 8 Hz at dt = 0.02 s), so impacts
  between decisions are counted, not aliased as spikes.

  Args:
    pos: (3,) seat position now, world (m).
    history: (2, 3) the seat positions one and two decisions ago (m).
    up: (3,) unit seat z axis, world.
    dt: decision period (s).
    valid: bool, False while `history` does not hold two real positions
      (the first two decisions of an episode): the result is 0 then.
  """
  acc = (pos - 2.0 * history[0] + history[1]) / dt**2
  return jp.where(valid, jp.dot(up, acc), 0.0)


def shaping_terms(progress, seat_pitch, seat_roll, action, prev_action,
                  foot_vel, stance, attitude, touched, seat_aw):
  """Shaping terms (unscaled, per second; progress per metre).

  Args:
    progress: m of geodesic distance to the goal gained this step.
    seat_pitch, seat_roll: rad, the seat's deviation from level.
    action, prev_action: policy actions of this and the previous step.
    foot_vel: (4, 3) toe velocities, world (m/s).
    stance: (4,) bool, feet the TG holds on the ground.
    attitude: rad^2, `upright(...)` of the trunk.
    touched: bool, a trunk/chair/passenger or leg-wall touch this step.
    seat_aw: m/s^2, Wk-weighted seat vertical acceleration this step.
  """
  slip = jp.sum(jp.sum(foot_vel[:, :2] ** 2, axis=-1) * stance)
  return {
      "progress": progress,
      "seat_level": seat_pitch**2 + seat_roll**2,
      "action_rate": jp.sum((action - prev_action) ** 2),
      "foot_slip": slip,
      "upright": attitude,
      "touch": jp.asarray(touched, jp.float32),
      "comfort": seat_aw**2,
  }


def combine(c, paper, shaping, ctrl_dt):
  """Scaled terms and their total. Returns (total, dict of scaled terms)."""
  dense = ctrl_dt / PAPER_DECISION_DT
  scaled = {}
  for k, v in paper.items():
    once = k in ("goal", "fall")
    scaled[k] = c.scales[k] * v * (1.0 if once else dense)
  for k, v in shaping.items():
    per = 1.0 if k == "progress" else ctrl_dt
    scaled[k] = c.scales[k] * v * per
  total = sum(scaled.values())
  return total, scaled

