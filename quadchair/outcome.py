"""How a control step came out: reward terms, termination, episode flags.

`Judge.outcome` reads one decision's readings (after `sanitize`) and the
episode's info and returns the reward (the paper's terms and the shaping
terms, `quadchair.rewards`), whether the episode ends and why (success:
arrived and held in the goal, `quadchair.arrival`; a fall: tilt, a
forbidden touch, out of bounds, diverged physics; or the time limit), and
what the next decision's comfort term needs (the seat site, the Wk filter).
`Judge.quick_fall` is the cheap part of the fall check that the step runs at
every TG update; `touching` is the geometric touch check both use (sample
spheres on the body's geoms against the stair boxes, floor and walls,
`quadchair.touch`): MJX contacts would cost a collision pair each.

MuJoCo Playground's locomotion envs call these `_get_reward` and
`_get_termination`; here they are one function because the reward's fall
and success terms are the termination's flags.
"""

import math

import jax
import jax.numpy as jp
import ml_collections
import mujoco
import numpy as np

from quadchair import arena as arena_lib
from quadchair import arrival
from quadchair import comfort
from quadchair import constants
from quadchair import gait
from quadchair import navigation
from quadchair import rewards
from quadchair import scene
from quadchair import sensors
from quadchair import touch


class Judge:
  """The task's reward and termination; see the module docstring."""

  def __init__(self, c: ml_collections.ConfigDict, model: mujoco.MjModel,
               ids: scene.Ids, arena: arena_lib.Arena, travel_sign: float,
               episode_steps: int):
    """`travel_sign`: +1 ascent, -1 descent (the robot walks backwards);
    `episode_steps`: the time limit in decisions."""
    self._config = c
    self._arena = arena
    self._trunk = ids.trunk
    self._travel_sign = travel_sign
    self._episode_steps = episode_steps
    # Sample spheres of what may not touch: trunk, chair and passenger
    # anything, legs (toes, wheels, LiDAR heads) the walls.
    self.body_samples = touch.samples_for(model, ids.body_geoms)
    leg_geoms = list(ids.toe_geoms) + list(ids.wheel_geoms) + [
        model.geom(n).id for n in ("lidar_left_head", "lidar_right_head")
    ]
    self.leg_samples = touch.samples_for(model, leg_geoms)
    self._seat_geom, self._seat_offset, self._seat_up = _seat_in_geom(
        model, ids)

  def touching(self, flight, geom_xpos, geom_xmat):
    """Trunk/chair/passenger touching stairs, floor or walls; legs walls;
    on the episode's staircase `flight` (a stair_mix.Draw)."""
    a = self._arena
    body = touch.world_points(self.body_samples, geom_xpos, geom_xmat)
    hit = touch.touching(body, self.body_samples.radius,
                         a.box_centers(flight), a.solid_at(flight), floor=True)
    if a.wall_centers.shape[0]:
      walls, wall_set = a.walls_at(flight), a.walls_set_at(flight)
      legs = touch.world_points(self.leg_samples, geom_xpos, geom_xmat)
      hit = hit | touch.touching(body, self.body_samples.radius, walls,
                                 wall_set, floor=False)
      hit = hit | touch.touching(legs, self.leg_samples.radius, walls,
                                 wall_set, floor=False)
    return hit

  def quick_fall(self, info, data):
    """Tilt beyond the limit or a forbidden touch (checked every TG update)."""
    tc = self._config.termination
    rot = data.xmat[self._trunk]
    fell = rot[2, 2] < math.cos(math.radians(tc.max_tilt_deg))
    if tc.touch:
      fell = fell | self.touching(self._arena.flight_of(info), data.geom_xpos,
                                  data.geom_xmat)
    return fell

  def seat_site(self, data):
    """World position (m) and unit z axis of the seat site (where the
    evaluator's seat_acc accelerometer sits), from its geom's pose."""
    rot = data.geom_xmat[self._seat_geom]
    return (data.geom_xpos[self._seat_geom] + rot @ self._seat_offset,
            rot @ self._seat_up)

  def outcome(self, info, readings: sensors.Readings, action, data,
              fell_during=False, finite=True):
    """Reward terms, termination and episode flags of one control step.

    `fell_during`: a fall seen at an intermediate TG update of this step.
    `finite`: False if the physics diverged (NaN/inf state): the episode
    ends as a fall ("diverged") with the fall penalty, on the readings
    `sanitize` made safe. `seat_pos` and `seat_wk` are what the env keeps
    in info for the next decision's comfort term.
    """
    c = self._config
    xy = readings.pos[:2]
    nav = self._arena.nav_direction(info, xy)
    yaw = sensors.yaw_of(readings.rot)
    twist = navigation.body_twist(nav, yaw)
    s = self._travel_sign
    heading_error = jp.arctan2(s * twist[1], s * twist[0])
    ang_vel_world = readings.rot @ readings.ang_vel_body
    tilt = jp.arccos(jp.clip(readings.rot[2, 2], -1.0, 1.0))

    lo, hi = info["goal_center"] - info["goal_half"], (
        info["goal_center"] + info["goal_half"]
    )
    in_goal = jp.all((xy >= lo) & (xy <= hi))
    speed = jp.linalg.norm(readings.lin_vel)
    held = arrival.update_hold(c.arrival, info["held"], in_goal, speed)
    fell = tilt > math.radians(c.termination.max_tilt_deg)
    touched = self.touching(self._arena.flight_of(info), data.geom_xpos,
                            data.geom_xmat)
    if c.termination.touch:
      fell = fell | touched
    b = self._arena.bounds_at(self._arena.flight_of(info))
    out_of_bounds = (xy[0] < b[0]) | (xy[0] > b[1]) | (xy[1] < b[2]) | (
        xy[1] > b[3]
    )
    diverged = ~jp.asarray(finite)
    fell = fell | out_of_bounds | diverged | fell_during
    success = arrival.arrived(c.arrival, held, in_goal, c.ctrl_dt) & ~fell
    timeout = (info["step"] >= info["limit"]) & ~success & ~fell
    done = success | fell | timeout

    paper = rewards.paper_terms(
        c.reward, readings.lin_vel, ang_vel_world, nav, heading_error,
        success, fell, speed_scale=info["fade"]
    )
    goal_distance = self._arena.goal_distance(info, xy)
    seat_pitch, seat_roll = sensors.pitch_roll(readings.seat_rot)
    foot_vel = (readings.toe_pos - info["prev_toe_pos"]) / c.ctrl_dt
    stance = ~gait.swing_mask(info["phase"])
    seat_pos, seat_up = self.seat_site(data)
    seat_wk, seat_aw = info["seat_wk"], jp.zeros(())
    if streams_wk(c.ctrl_dt):  # else check_config keeps the scale at 0
      # Two earlier decisions' positions are held from the third on.
      acc = rewards.seat_vertical_acc(seat_pos, info["seat_hist"], seat_up,
                                      c.ctrl_dt, (info["step"] > 2) & finite)
      seat_wk, seat_aw = comfort.wk_filter_step(seat_wk, acc, c.ctrl_dt)
    shaping = rewards.shaping_terms(
        progress=info["goal_distance"] - goal_distance,
        seat_pitch=seat_pitch - c.chair.recline,  # from the commanded pose
        seat_roll=seat_roll,
        action=action,
        prev_action=info["prev_action"],
        foot_vel=foot_vel,
        stance=stance,
        attitude=rewards.upright(*sensors.pitch_roll(readings.rot),
                                 c.reward.upright_free_pitch),
        touched=touched,
        seat_aw=seat_aw,
    )
    total, terms = rewards.combine(c.reward, paper, shaping, c.ctrl_dt)
    # A diverged step earns the fall penalty alone, whatever NaN it saw.
    fall_only = c.reward.scales.fall * c.reward.fall
    terms = {k: jp.where(diverged, fall_only if k == "fall" else 0.0, v)
             for k, v in terms.items()}
    total = jp.where(diverged, fall_only, total)
    return {
        "reward": total,
        "terms": terms,
        "done": done,
        "success": success,
        "in_goal": in_goal,
        "held": held,
        "speed": speed,
        "fell": fell,
        "touched": touched,
        "diverged": diverged,
        "timeout": timeout,
        "goal_distance": goal_distance,
        "seat_pitch": seat_pitch,
        "seat_roll": seat_roll,
        "tilt": tilt,
        "seat_aw": seat_aw,
        "seat_wk": seat_wk,
        "seat_pos": seat_pos,
    }


  def conclude(self, info, readings: sensors.Readings, action, data, fell,
               finite):
    """(outcome, info for the next decision): `outcome`, and the entries
    of `initial_info` it carries on."""
    out = self.outcome(info, readings, action, data, fell, finite)
    seat_abs = jp.maximum(jp.abs(out["seat_pitch"]), jp.abs(out["seat_roll"]))
    info = {
        **info,
        "prev_action": action,
        "prev_lin_vel": readings.lin_vel,
        "prev_toe_pos": readings.toe_pos,
        "seat_hist": jp.stack([out["seat_pos"], info["seat_hist"][0]]),
        "seat_wk": out["seat_wk"],
        "goal_distance": out["goal_distance"],
        "held": out["held"],
        "episode_return": info["episode_return"] + out["reward"],
        "seat_max": jp.maximum(info["seat_max"], seat_abs),
        "truncation": out["timeout"].astype(jp.float32),
        "time_out": out["timeout"].astype(jp.float32),
        # A time-out before the full limit: a staggered first episode
        # (`StairEnv.stagger`), which the curriculum does not count.
        "cut": (out["timeout"] & (info["limit"] < self._episode_steps)
                ).astype(jp.float32),
    }
    return out, info

  @staticmethod
  def initial_info(readings: sensors.Readings, action_size: int) -> dict:
    """The info entries `conclude` carries over an episode, at its start
    (`goal_distance` aside: the arena's, once the episode's info is)."""
    return {
        "held": jp.zeros((), jp.int32),  # decisions stood in the goal
        "prev_action": jp.zeros(action_size),
        "prev_lin_vel": jp.zeros(3),
        "prev_toe_pos": readings.toe_pos,
        # Seat site positions of the last two decisions (m): Readings carry
        # none, so the first two decisions fill them (outcome ignores them
        # until then) and the Wk filter starts at rest.
        "seat_hist": jp.zeros((2, 3)),
        "seat_wk": comfort.wk_filter_init(),
        "episode_return": jp.zeros(()),
        "seat_max": jp.zeros(()),
        "truncation": jp.zeros(()),
        "time_out": jp.zeros(()),
        "cut": jp.zeros(()),
    }


def streams_wk(ctrl_dt: float) -> bool:
  """Whether the streaming Wk filter runs at the decision rate."""
  return 1.0 / ctrl_dt >= comfort.STREAM_MIN_RATE_HZ * (1 - 1e-9)


def physics_finite(data, readings: sensors.Readings):
  """False once the physics state or a reading is NaN or infinite."""
  leaves = [data.qpos, data.qvel] + list(readings)
  return jp.all(jp.array([jp.all(jp.isfinite(x)) for x in leaves]))


def sanitize(readings: sensors.Readings, finite) -> sensors.Readings:
  """Readings with non-finite values replaced (an upright pose at rest), so
  a diverged step yields finite observations, rewards and metrics."""
  safe = sensors.Readings(*[jp.zeros_like(x) for x in readings])._replace(
      rot=jp.eye(3), seat_rot=jp.eye(3)
  )
  return jax.tree_util.tree_map(
      lambda x, s: jp.where(finite, x, s), readings, safe
  )


def _seat_in_geom(model: mujoco.MjModel, ids: scene.Ids):
  """(geom, offset (3,) m, z axis (3,)): the seat site in the frame of a
  geom on its body. Every backend's data carry geom poses (CpuSim's view has
  no body xpos), so the judge finds the site from them."""
  body = ids.seat_body
  if model.site_bodyid[ids.seat_site] != body:
    raise ValueError(f"site {constants.SEAT_SITE!r} is not on body"
                     f" {constants.SEAT_BODY!r}")
  geom = int(np.flatnonzero(model.geom_bodyid == body)[0])
  rot_g, rot_s = np.zeros(9), np.zeros(9)
  mujoco.mju_quat2Mat(rot_g, model.geom_quat[geom])
  mujoco.mju_quat2Mat(rot_s, model.site_quat[ids.seat_site])
  rot_g, rot_s = rot_g.reshape(3, 3), rot_s.reshape(3, 3)
  offset = rot_g.T @ (model.site_pos[ids.seat_site] - model.geom_pos[geom])
  return (geom, offset.astype(np.float32),
          (rot_g.T @ rot_s[:, 2]).astype(np.float32))
