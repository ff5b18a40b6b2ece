"""The control law: one policy action to the actuators' targets.

At every TG update (`env.tg_dt`) of a decision the held action becomes
actuator targets:

  navigation direction at the trunk -> Twist (forward, left)
  PMTG: TG phase + frequency offsets, TG blend + foot residuals (low-passed)
  the arrival fade (TG and residuals fade to the stance in the goal)
  leg IK -> joint targets; chair levelling rule -> chair targets
  the seat suspension's levelling, skyhook and horizontal forces (where on)

`ControlLaw` holds what that needs (gait, stance, leg geometry, the chair's
plant, the arena's direction field) and is pure JAX: the MJX env's step and
the CPU evaluator (`cpu_sim.Controller`, through `StairEnv.control`) run
the same function. `home_pose` gives the episode's start stance and the PD
targets holding it.
"""

import math

import jax.numpy as jp
import mujoco
import numpy as np

from quadchair import arrival
from quadchair import chair
from quadchair import constants
from quadchair import gait
from quadchair import kinematics
from quadchair import navigation
from quadchair import posture
from quadchair import scene
from quadchair import sensors
from quadchair import suspension


def stance_feet(c) -> np.ndarray:
  """(4, 3) the TG's stance feet in the trunk frame (m): the nominal feet
  shifted by `c.stance_shift_x` and `c.stance_depth` below the hips."""
  stance = posture.NOMINAL_FEET + np.array([c.stance_shift_x, 0, 0])
  stance[:, 2] = -c.stance_depth
  return stance


def home_pose(c, model: mujoco.MjModel, ids: scene.Ids, stance: np.ndarray,
              geometry: kinematics.LegGeometry):
  """(qpos (nq,), ctrl (nu,)): the model's home keyframe with the legs at
  `stance` (4, 3) m (trunk frame) and their PD targets holding it."""
  d = mujoco.MjData(model)
  mujoco.mj_resetDataKeyframe(model, d, 0)
  q_legs, ok = kinematics.inverse(stance, geometry)
  if not bool(np.all(ok)):
    raise ValueError(
        f"stance_shift_x={c.stance_shift_x}, stance_depth="
        f"{c.stance_depth} put the feet out of reach"
    )
  legs = posture.leg_qpos(np.asarray(q_legs))
  leg_adr = np.array([
      model.joint(f"{leg}_{j}").qposadr[0]
      for leg in constants.LEGS
      for j in ("hip", "upper1", "upper2", "lower", "wheel")
  ])
  qpos = np.asarray(d.qpos).copy()
  qpos[leg_adr] = legs
  ctrl = np.asarray(d.ctrl).copy()
  ctrl[ids.leg_act.reshape(-1)] = legs.reshape(4, 5)[:, :4].reshape(-1)
  return qpos, ctrl


class ControlLaw:
  """PMTG, IK, the chair rule and the suspension; see the module docstring.

  `c` is the env config; `arena` gives the direction field and the goal
  distance; `plant` is the chair's (`chair.plant`).
  """

  def __init__(self, c, model: mujoco.MjModel, ids: scene.Ids, arena,
               geometry: kinematics.LegGeometry, plant: chair.Plant,
               stance: np.ndarray):
    self._config = c
    self._ids = ids
    self._arena = arena
    self._geometry = geometry
    self._plant = plant
    self._stance = jp.asarray(stance, jp.float32)
    self._nu = model.nu
    self._descent = c.task == "descent"
    self._travel_sign = -1.0 if self._descent else 1.0
    self._gait = gait.GaitParams.from_config(c.gait)
    # kg the seat suspension carries besides the passenger.
    self._sprung_structure = suspension.structure_mass(
        model, ids.seat_body, ids.passenger)
    slide = plant.slide_dof
    self._slide_damping = (float(model.dof_damping[slide])
                           if slide >= 0 else 0.0)

  def __call__(self, info, pos, rot, action, fb: chair.Feedback):
    """Actuator targets for `action` given the trunk pose (world) and the
    chair's measurements (`chair.feedback` of the data).

    Returns the (nu,) ctrl vector and the info entries the step updates.
    """
    c = self._config
    nav = self._arena.nav_direction(info, pos[:2])
    twist = navigation.body_twist(nav, sensors.yaw_of(rot))
    gs = gait.step(info["phase"], action, twist, self._travel_sign,
                   self._gait, c.tg_dt)
    ramp = jp.clip((info["tg_step"] + 1) * c.tg_dt / max(c.gait_ramp_s, 1e-6),
                   0.0, 1.0)
    residuals = gs.residuals
    if c.residual_filter_s > 0:
      alpha = 1.0 - math.exp(-c.tg_dt / c.residual_filter_s)
      residuals = info["residuals"] + alpha * (residuals - info["residuals"])
    # The TG ramps up at the start; TG and residuals fade out at the goal
    # (arrival), to the stance; the fade never comes back in an episode.
    fade = jp.minimum(info["fade"], self.arrival_fade(info, pos[:2]))
    targets = self._stance + fade * (ramp * gs.tg_offset + residuals)
    q, _ = kinematics.inverse(targets, self._geometry)
    pitch, _ = sensors.pitch_roll(rot)
    pitch_f = chair.filter_pitch(c.chair, info["pitch_filtered"], pitch,
                                 c.tg_dt)
    ids = self._ids
    ctrl = jp.zeros(self._nu)
    ctrl = ctrl.at[ids.leg_act[:, 0]].set(q[:, 0])
    ctrl = ctrl.at[ids.leg_act[:, 1]].set(q[:, 1])
    ctrl = ctrl.at[ids.leg_act[:, 2]].set(0.0)
    ctrl = ctrl.at[ids.leg_act[:, 3]].set(q[:, 2])
    ctrl = ctrl.at[ids.wheel_act].set(0.0)
    ctrl = ctrl.at[ids.chair_act].set(
        chair.targets(c.chair, pitch_f, pitch, self._descent, fb,
                      self._plant)
    )
    updates = {}
    if ids.suspension_act >= 0:
      ctrl, updates = self._suspension(info, rot, fb, ctrl)
    updates.update({
        "phase": gs.new_phase,
        "residuals": residuals,
        "targets": targets,
        "frequency": gs.frequency,
        "twist": twist,
        "fade": fade,
        "pitch_filtered": pitch_f,
    })
    return ctrl, updates

  def _suspension(self, info, rot, fb: chair.Feedback, ctrl):
    """The seat suspension's forces in `ctrl`, and the filter states they
    update: levelling, the horizontal slides' feed-forward, skyhook."""
    c = self._config
    sc = c.chair.suspension
    ids = self._ids
    updates = {}
    sprung = self._sprung_structure + info["mass"]
    force = suspension.leveling_force(sprung, rot, fb.arm_angle)
    if len(ids.horizontal_act):
      acc_low = suspension.follow_step(
          sc, fb.trunk_vel, info["trunk_vel"], info["chair_acc_low"],
          c.tg_dt, info["tg_step"] > 0)
      ctrl = ctrl.at[ids.horizontal_act].set(
          suspension.horizontal_force(sprung, fb.horizontal_axes, acc_low))
      updates["trunk_vel"] = jp.asarray(fb.trunk_vel, jp.float32)
      updates["chair_acc_low"] = jp.asarray(acc_low, jp.float32)
    if sc.skyhook > 0:
      seat_v, seat_v_low = suspension.seat_velocity_step(
          sc, fb.seat_z, info["seat_z"], info["seat_v_low"], c.tg_dt,
          info["tg_step"] > 0)
      force = suspension.active_force(sc, force, seat_v, fb.stroke_rate,
                                      self._slide_damping)
      updates["seat_z"] = jp.asarray(fb.seat_z, jp.float32)
      updates["seat_v_low"] = jp.asarray(seat_v_low, jp.float32)
    return ctrl.at[ids.suspension_act].set(force), updates

  def arrival_fade(self, info, xy):
    """The TG amplitude scale at plan point `xy` (arrival.fade)."""
    distance = self._arena.goal_distance(info, xy)
    d = arrival.centre_distance(distance, xy, info["goal_center"],
                                info["goal_half"])
    return arrival.fade(self._config.arrival, d)

  def initial_info(self, readings: sensors.Readings) -> dict:
    """The info entries this law carries over an episode, at its start."""
    pitch, _ = sensors.pitch_roll(readings.rot)
    return {
        "phase": gait.init_phase(self._gait),
        "residuals": jp.zeros((4, 3)),
        "targets": self._stance,
        "frequency": jp.full((4,), self._gait.frequency),
        "twist": jp.array([self._travel_sign, 0.0]),
        # The TG's arrival fade: the least `arrival_fade` seen so far.
        "fade": jp.ones(()),
        "pitch_filtered": pitch,
        # The seat's height and low-passed vertical velocity (m, m/s) for
        # the suspension's skyhook (updated where it is on); the first
        # control step fills them.
        "seat_z": jp.zeros(()),
        "seat_v_low": jp.zeros(()),
        # The trunk's velocity and the chair's low-passed acceleration (m/s,
        # m/s^2, world) for the horizontal slides' feed-forward, likewise.
        "trunk_vel": jp.zeros(3),
        "chair_acc_low": jp.zeros(3),
    }
