"""The MJX stair environment: ascent and descent with a seated passenger.

`StairEnv.reset(rng) -> State` and `StairEnv.step(state, action) -> State`
on brax's `State` pytree, for one environment (vmap it for thousands). A
control step holds the policy action for `ctrl_dt`:

  navigation direction at the trunk -> Twist (forward, left)
  PMTG: TG phase + frequency offsets, TG blend + foot residuals -> targets
  leg IK -> joint targets; chair levelling rule -> chair targets (and the
  seat suspension's levelling force, where it is on)
  mjx.step x (ctrl_dt / sim_dt) under lax.scan
  Readings (LiDAR rays, IMU, toe forces, joints) -> observation, reward,
  termination; curriculum update and automatic reset on episode end.

The curriculum level and everything else that changes over an episode live
in `State.info`; `step` returns new dicts. The riser height moves the stair
boxes (mocap bodies), the passenger mass replaces the passenger's mass and
inertia in the model used by that environment's step, the goal selects a
precomputed navigation field.

Physics is a backend (`quadchair.physics`, `env.backend`): MJX for GPUs, or
C MuJoCo on a thread pool called from the same jitted step, for CPUs. The
control and observation functions (`control`, `observe`, `outcome`) are
public and backend-free: the CPU MuJoCo evaluator calls the same ones.
"""

import math
from typing import Any

from brax.envs.base import State
import jax
import jax.numpy as jp
import ml_collections
import mujoco
import numpy as np

from quadchair import arrival
from quadchair import chair
from quadchair import comfort
from quadchair import constants
from quadchair import curriculum
from quadchair import gait
from quadchair import kinematics
from quadchair import navigation
from quadchair import physics
from quadchair import posture
from quadchair import rewards
from quadchair import scene
from quadchair import sensors
from quadchair import stairs
from quadchair import suspension
from quadchair import touch
from quadchair import variant

TASKS = ("ascent", "descent")
GRAVITY = 9.81  # m/s^2
FORCE_SCALE = 1.0 / 1000.0  # N -> observation units


def default_config(task: str = "ascent") -> ml_collections.ConfigDict:
  """Environment config; `task` is "ascent" or "descent"."""
  c = ml_collections.ConfigDict()
  c.task = task
  c.stairs = ml_collections.ConfigDict(
      dict(vars(stairs.scene_spec("stairs")))
  )
  c.ctrl_dt = 0.02  # s, policy decision period (the action is held)
  # s, TG + IK + PD target update period: every physics step (200 Hz). At
  # 50 Hz the PD targets jump every 20 ms and the open-loop trot falls 2.5x
  # sooner (experiments/gait_stability/README.md).
  c.tg_dt = 0.005
  c.sim_dt = 0.005  # s, physics step
  c.episode_length_s = 40.0  # s, the paper's time limit
  # The TG's amplitude ramps from 0 to full over this time after a reset, so
  # the robot starts from a still stance (the reference held the trunk
  # still for its first second instead).
  c.gait_ramp_s = 0.5
  # Fore/aft shift (m) of the TG's stance feet (the reference's TG bases)
  # so the trot's support diagonals pass under the loaded centre of mass:
  # the passenger sits ahead of the trunk centre (COM +0.05 m with 10 kg,
  # +0.12 m with 57 kg aboard).
  c.stance_shift_x = 0.0
  # Feet below the hip axes (m) in the TG's stance; deeper lifts the trunk,
  # chair and passenger over the treads (the reference: 0.44 m).
  c.stance_depth = posture.STANCE_DEPTH
  # First-order low-pass time constant (s) of the foot residuals between
  # TG updates; 0 applies each decision's residuals at once (a step).
  # 0.05 s lets exploration noise (std 0.25) survive 4x longer than steps
  # do (experiments/gait_stability/README.md) and still settles in 0.15 s.
  c.residual_filter_s = 0.05
  # Physics: "mjx" (MJX, for GPUs), "mujoco" (C MuJoCo on a thread pool,
  # called from the jitted step: the fast choice on a CPU) or "auto" (MJX
  # where JAX has an accelerator, else C MuJoCo).
  c.backend = "auto"
  c.impl = "jax"  # MJX implementation: "jax" or "warp" (needs warp-lang)
  c.mujoco_threads = 0  # C MuJoCo threads; 0 = all cores this process has
  # What the backend simulates: "full" (the MJCF, as evaluation does) or
  # "training" (quadchair.variant: held joints welded, toe contacts only).
  c.physics_model = "full"
  c.gait = gait.default_config()
  c.lidar = sensors.lidar_config()
  c.reward = rewards.default_config("paper")
  c.curriculum = curriculum.default_config()
  c.chair = chair.default_config()
  c.termination = ml_collections.ConfigDict()
  c.termination.max_tilt_deg = 45.0  # trunk tilt that counts as a fall
  c.termination.touch = True  # trunk/chair/passenger touching = a fall
  c.arrival = arrival.default_config()  # what success means; see arrival
  c.start = ml_collections.ConfigDict()
  c.start.xy_noise = 0.15  # m, uniform +- around the nominal start
  c.start.yaw_noise_deg = 10.0  # uniform +-
  c.nav = ml_collections.ConfigDict()
  c.nav.resolution = 0.05  # m
  c.nav.robot_radius = 0.40  # m, the robot's half width
  return c


def check_config(c) -> None:
  """Raises ValueError with a one-line fix for a config that cannot run."""
  if c.task not in TASKS:
    raise ValueError(f"unknown task {c.task!r}: use 'ascent' or 'descent'")
  if c.impl not in ("jax", "warp"):
    raise ValueError(f"unknown impl {c.impl!r}: use 'jax' or 'warp'")
  physics.check_backend(c.backend, c.mujoco_threads)
  variant.check(c.physics_model)
  if not 0 < c.sim_dt <= c.tg_dt <= c.ctrl_dt:
    raise ValueError("need 0 < sim_dt <= tg_dt <= ctrl_dt")
  for fine, coarse in (("sim_dt", "tg_dt"), ("tg_dt", "ctrl_dt")):
    ratio = c[coarse] / c[fine]
    if abs(ratio - round(ratio)) > 1e-6:
      raise ValueError(
          f"{coarse}={c[coarse]} must be a multiple of {fine}={c[fine]}"
      )
  if not c.residual_filter_s >= 0:
    raise ValueError("residual_filter_s must be >= 0 (s; 0 = no filter)")
  if c.episode_length_s < c.ctrl_dt:
    raise ValueError("episode_length_s shorter than one control step")
  sensors.check_lidar(c.lidar)
  rewards.check(c.reward)
  if c.reward.scales.comfort and not streams_wk(c.ctrl_dt):
    raise ValueError(
        f"reward.scales.comfort={c.reward.scales.comfort} at ctrl_dt="
        f"{c.ctrl_dt} s: the comfort term's Wk filter needs ctrl_dt <="
        f" {1 / comfort.STREAM_MIN_RATE_HZ:g} s; set the scale to 0"
    )
  curriculum.check(c.curriculum)
  arrival.check(c.arrival, c.episode_length_s)
  chair.check(c.chair)
  gait.GaitParams.from_config(c.gait)
  _check_stairs(c)


def _check_stairs(c) -> None:
  """The staircase must build, and its tallest riser (the curriculum's or
  the staircase's own) lie within the legs' reach: the TG's swing apex plus
  the residual."""
  tallest = max(curriculum.max_riser(c.curriculum), c.stairs.riser)
  reach = c.gait.height + c.gait.residual_scale
  if tallest > reach + 1e-9:
    raise ValueError(
        f"a {tallest:g} m riser (env.curriculum.kick_max + top_riser_above,"
        f" or env.stairs.riser) is above the legs' reach, env.gait.height +"
        f" residual_scale = {reach:g} m: lower the riser")
  try:
    spec = scene.spec_from(c.stairs.to_dict())
    spec.replace(riser=max(spec.riser, tallest),
                 max_riser=max(spec.max_riser, tallest))
  except stairs.StairError as e:
    raise ValueError(f"env.stairs: {e}") from None


class StairEnv:
  """Brax-style environment for one robot; see the module docstring."""

  def __init__(self, config: ml_collections.ConfigDict | None = None):
    c = default_config() if config is None else config
    check_config(c)
    self._config = c
    self._descent = c.task == "descent"
    self._travel_sign = -1.0 if self._descent else 1.0
    self._gait = gait.GaitParams.from_config(c.gait)
    self._n_substeps = int(round(c.tg_dt / c.sim_dt))
    self._n_tg = int(round(c.ctrl_dt / c.tg_dt))
    self._episode_steps = int(round(c.episode_length_s / c.ctrl_dt))

    spec = scene.spec_from(c.stairs.to_dict())
    tallest = curriculum.max_riser(c.curriculum)  # the tallest it will see
    if spec.riser < tallest:
      spec = spec.replace(riser=tallest,
                          max_riser=max(spec.max_riser, tallest))
    # The C MuJoCo model of this scene (the evaluator, trip and renderer
    # use it); the physics backend loads its own variant of the same MJCF.
    self.mj_model, self.built = scene.load(spec, c.task, sensors="mjcf+toe",
                                           suspension=c.chair.suspension)
    self.mj_model.opt.timestep = c.sim_dt
    self.ids = scene.Ids.resolve(self.mj_model, self.built)
    # kg the seat suspension carries besides the passenger.
    self._sprung_structure = suspension.structure_mass(
        self.mj_model, self.ids.seat_body, self.ids.passenger)
    self.chair_plant = chair.plant(self.mj_model, self.ids.seat_body)
    slide = self.chair_plant.slide_dof
    self._slide_damping = (float(self.mj_model.dof_damping[slide])
                           if slide >= 0 else 0.0)
    self._seat_geom, self._seat_offset, self._seat_up = _seat_in_geom(
        self.mj_model, self.ids)
    self.geometry = kinematics.LegGeometry.from_model(self.mj_model)
    self.physics = self._make_physics(spec)

    m = self.mj_model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    # Episodes start in the (shifted) home stance.
    self._action_size = gait.action_size(self._gait)
    self._stance = posture.NOMINAL_FEET + np.array([c.stance_shift_x, 0, 0])
    self._stance[:, 2] = -c.stance_depth
    q_legs, ok = kinematics.inverse(self._stance, self.geometry)
    if not bool(np.all(ok)):
      raise ValueError(
          f"stance_shift_x={c.stance_shift_x}, stance_depth="
          f"{c.stance_depth} put the feet out of reach"
      )
    # Trunk origin above the walking surface in that stance (m).
    self._stand_height = c.stance_depth + stairs.TOE_RADIUS
    legs = posture.leg_qpos(np.asarray(q_legs))
    leg_adr = np.array([
        m.joint(f"{leg}_{j}").qposadr[0]
        for leg in constants.LEGS
        for j in ("hip", "upper1", "upper2", "lower", "wheel")
    ])
    self._home_qpos = np.asarray(d.qpos).copy()
    self._home_qpos[leg_adr] = legs
    self._home_ctrl = np.asarray(d.ctrl).copy()
    self._home_ctrl[self.ids.leg_act.reshape(-1)] = (
        legs.reshape(4, 5)[:, :4].reshape(-1)
    )

    # Navigation fields, one per curriculum goal distance: a goal `dist` m
    # along the line from the start to the scene's full goal (7 m away on
    # the paper's stair).
    start, full = self.built.start(c.task), self.built.goals[c.task]
    full_distance = math.hypot(full.center[0] - start.x,
                               full.center[1] - start.y)
    self._goal_fracs = [
        min(dist / full_distance, 1.0)
        for dist in curriculum.goal_distances(c.curriculum)
    ]
    goals = [self.built.goal(c.task, f) for f in self._goal_fracs]
    hmap = navigation.rasterize(self.built, c.nav.resolution)
    field = navigation.build_field(
        hmap, goals, robot_radius=c.nav.robot_radius
    )
    navigation.check_reachable(field, self.built, c.task, len(goals) - 1)
    self._field = navigation.FieldArrays.from_field(field)
    self._goal_center = np.array([g.center for g in goals])
    self._goal_half = np.array([g.half_size for g in goals])

    # Geometry for touch checks and the stair surface.
    self._body_samples = touch.samples_for(m, self.ids.body_geoms)
    leg_geoms = list(self.ids.toe_geoms) + list(self.ids.wheel_geoms) + [
        m.geom(n).id for n in ("lidar_left_head", "lidar_right_head")
    ]
    self._leg_samples = touch.samples_for(m, leg_geoms)
    self._solid = touch.box_set(self.built.solid_boxes)
    self._walls = touch.box_set(self.built.wall_boxes)
    self._wall_centers = touch.wall_centers(self.built)
    self._solid_levels = np.array(
        [b.level for b in self.built.solid_boxes], float
    )
    self._solid_top_offset = np.array(
        [b.top_offset for b in self.built.solid_boxes]
    )
    x0, x1, y0, y1 = self.built.bounds
    self._bounds = np.array([x0 - 1.0, x1 + 1.0, y0 - 1.0, y1 + 1.0])
    self._passenger_mass0 = float(m.body_mass[self.ids.passenger])

  # ------------------------------------------------------------------
  # Brax Env interface
  # ------------------------------------------------------------------

  @property
  def config(self) -> ml_collections.ConfigDict:
    return self._config

  @property
  def action_size(self) -> int:
    return self._action_size

  @property
  def observation_size(self) -> dict[str, tuple[int, ...]]:
    abstract = jax.eval_shape(self.reset, jax.random.PRNGKey(0))
    return jax.tree_util.tree_map(lambda x: x.shape, abstract.obs)

  @property
  def backend(self) -> str:
    return self.physics.name

  @property
  def dt(self) -> float:
    return self._config.ctrl_dt

  @property
  def stance(self) -> np.ndarray:
    """(4, 3) the TG's stance feet in the trunk frame (m)."""
    return self._stance.copy()

  @property
  def stand_height(self) -> float:
    """Trunk origin above the walking surface in the TG's stance (m)."""
    return self._stand_height

  @property
  def episode_steps(self) -> int:
    return self._episode_steps

  @property
  def unwrapped(self):
    return self

  def reset(self, rng: jax.Array) -> State:
    rng, key_cur = jax.random.split(rng)
    return self.reset_at(rng, curriculum.init(self._config.curriculum,
                                              key_cur))

  def reset_at(self, rng: jax.Array, cur: curriculum.State,
               table: curriculum.Table | None = None) -> State:
    """A new episode at curriculum state `cur` (a resumed run's levels),
    with the population's level table `table` (empty if None)."""
    data, info, obs = self._reset_episode(rng, cur, table=table)
    zero = jp.zeros(())
    metrics = self._zero_metrics()
    return _strong(State(data, obs, zero, zero, metrics, info))

  def step(self, state: State, action: jax.Array) -> State:
    c = self._config
    info = state.info
    data = state.pipeline_state
    trunk = self.ids.trunk
    last = self._n_tg - 1

    def tg_update(carry, i):
      data, info, fell = carry
      ctrl, updates = self.control(
          info, data.xpos[trunk], data.xmat[trunk], action,
          chair.feedback(data, self.chair_plant)
      )
      data = self.physics.step(data, ctrl, info["mass"], self._n_substeps,
                               sense=i == last)
      info = {**info, **updates, "tg_step": info["tg_step"] + 1}
      return (data, info, fell | self.quick_fall(info, data)), None

    (data, info, fell), _ = jax.lax.scan(
        tg_update, (data, info, jp.zeros((), bool)), jp.arange(self._n_tg)
    )
    # The rays are cast once, on the data each env keeps (stepped, or reset
    # where the episode ended), instead of on both.
    readings = self.physics.readings(data, lidar=False)
    info, readings, finite = self.begin_finish(info, readings, data)
    seen = info  # what this decision's observation reads
    out, info = self.conclude(info, readings, action, data, fell, finite)
    reward, terms = out["reward"], out["terms"]
    done, success = out["done"], out["success"]
    ep_return = info["episode_return"]
    metrics = self._metrics(info, terms, out, done, success, ep_return)

    # Curriculum, then automatic reset of finished episodes.
    rng, key_reset = jax.random.split(info["rng"])
    cur = curriculum.State(info["level"], info["history"], info["count"])
    cur = curriculum.advance(c.curriculum, cur, info["cur_table"], done,
                             success, jax.random.fold_in(key_reset, 1))
    info = {**info, "rng": rng}
    r_data, r_info, r_readings = self._reset_state(
        key_reset, cur, active=done, lidar=False, table=info["cur_table"])
    keep = {"truncation", "time_out"}
    select = lambda a, b: jp.where(done, a, b)
    data = jax.tree_util.tree_map(select, r_data, data)
    readings = jax.tree_util.tree_map(select, r_readings, readings)
    readings = readings._replace(lidar=self.physics.lidar(data))
    obs = self.observe(
        {k: jax.tree_util.tree_map(select, r_info[k], v)
         for k, v in seen.items()}, readings)
    info = {
        k: (v if k in keep else jax.tree_util.tree_map(select, r_info[k], v))
        for k, v in info.items()
    }
    return _strong(
        State(data, obs, reward, done.astype(jp.float32), metrics, info)
    )

  def share_curriculum(self, state: State, axis_name=None) -> State:
    """Pools the episodes that ended in this step of a batch of envs
    ([envs, ...], and over `axis_name`'s devices) into the level table each
    env carries, so every reset draws from the population's outcomes (the
    trainer calls it after each vmapped `step`)."""
    cc = self._config.curriculum
    m = state.metrics
    level = jp.round(m["episode/level"]).astype(jp.int32)  # ended episodes'
    new = curriculum.counts(cc, level, state.done > 0, m["episode/success"])
    if axis_name is not None:
      new = jax.lax.psum(new, axis_name)
    old = jax.tree_util.tree_map(lambda x: x[0], state.info["cur_table"])
    table = curriculum.record(cc, old, new)
    shared = jax.tree_util.tree_map(
        lambda t, x: jp.broadcast_to(t, x.shape), table,
        state.info["cur_table"])
    return state.replace(info={**state.info, "cur_table": shared})

  # ------------------------------------------------------------------
  # Shared control / observation / outcome (used by the CPU evaluator)
  # ------------------------------------------------------------------

  def finish_step(self, info, readings: sensors.Readings, action, data, fell):
    """Observation, outcome and info after the physics of one decision.

    `data` needs qpos, qvel, geom_xpos and geom_xmat (MJX Data or a view of
    C MuJoCo's); `fell` is a fall seen at an intermediate TG update.
    """
    info, readings, finite = self.begin_finish(info, readings, data)
    obs = self.observe(info, readings)
    out, info = self.conclude(info, readings, action, data, fell, finite)
    return obs, out, info

  def begin_finish(self, info, readings: sensors.Readings, data):
    """(info, readings, finite) that a decision's observation sees: the
    step counted, non-finite readings made safe."""
    info = {**info, "step": info["step"] + 1}
    finite = physics_finite(data, readings)
    return info, _sanitize(readings, finite), finite

  def conclude(self, info, readings: sensors.Readings, action, data, fell,
               finite):
    """(outcome, info for the next decision) after `begin_finish`."""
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
    }
    return out, info

  def nav_direction(self, info, xy):
    f = self._field
    return navigation.lookup(
        f.direction, f.origin, f.resolution, info["goal_index"], xy
    )

  def control(self, info, pos, rot, action, fb: chair.Feedback):
    """Actuator targets for `action` given the trunk pose (world) and the
    chair's measurements (`chair.feedback` of the data).

    Returns the (nu,) ctrl vector and the info entries the step updates.
    """
    c = self._config
    yaw = sensors.yaw_of(rot)
    twist = navigation.body_twist(self.nav_direction(info, pos[:2]), yaw)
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
    targets = jp.asarray(self._stance, jp.float32) + fade * (
        ramp * gs.tg_offset + residuals
    )
    q, _ = kinematics.inverse(targets, self.geometry)
    pitch, _ = sensors.pitch_roll(rot)
    pitch_f = chair.filter_pitch(c.chair, info["pitch_filtered"], pitch,
                                 c.tg_dt)
    ids = self.ids
    ctrl = jp.zeros(self.mj_model.nu)
    ctrl = ctrl.at[ids.leg_act[:, 0]].set(q[:, 0])
    ctrl = ctrl.at[ids.leg_act[:, 1]].set(q[:, 1])
    ctrl = ctrl.at[ids.leg_act[:, 2]].set(0.0)
    ctrl = ctrl.at[ids.leg_act[:, 3]].set(q[:, 2])
    ctrl = ctrl.at[ids.wheel_act].set(0.0)
    ctrl = ctrl.at[ids.chair_act].set(
        chair.targets(c.chair, pitch_f, pitch, self._descent, fb,
                      self.chair_plant)
    )
    updates = {}
    if ids.suspension_act >= 0:
      sc = c.chair.suspension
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
      ctrl = ctrl.at[ids.suspension_act].set(force)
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

  def arrival_fade(self, info, xy):
    """The TG amplitude scale at plan point `xy` (arrival.fade)."""
    d = arrival.centre_distance(self.goal_distance(info, xy), xy,
                                info["goal_center"], info["goal_half"])
    return arrival.fade(self._config.arrival, d)

  def observe(self, info, readings: sensors.Readings):
    """Policy ("state") and critic ("privileged_state") observations."""
    c = self._config
    rot_t = readings.rot.T
    acc_world = (readings.lin_vel - info["prev_lin_vel"]) / c.ctrl_dt
    proper = acc_world + jp.array([0.0, 0.0, GRAVITY])
    gravity_body = rot_t @ jp.array([0.0, 0.0, -1.0])
    toe_body = jp.einsum("ij,lj->li", rot_t, readings.toe_force)
    lidar = readings.lidar / c.lidar.max_range
    yaw = sensors.yaw_of(readings.rot)
    twist = navigation.body_twist(self.nav_direction(info, readings.pos[:2]),
                                  yaw)
    state = jp.concatenate([
        (info["residuals"] / self._gait.residual_scale).reshape(-1),
        info["targets"].reshape(-1),
        lidar,
        rot_t @ proper / GRAVITY,
        readings.ang_vel_body,
        gravity_body,
        toe_body.reshape(-1) * FORCE_SCALE,
        readings.joint_pos,
        readings.joint_vel * 0.1,
        info["frequency"] - self._gait.frequency,
        gait.phase_features(info["phase"]),
        twist * info["fade"],  # the navigation's command, fading at the goal
    ])
    goal_rel = info["goal_center"] - readings.pos[:2]
    goal_body = jp.array([
        jp.cos(yaw) * goal_rel[0] + jp.sin(yaw) * goal_rel[1],
        -jp.sin(yaw) * goal_rel[0] + jp.cos(yaw) * goal_rel[1],
    ])
    height = readings.pos[2] - self.surface_height(info["riser"],
                                                   readings.pos[:2])
    seat_pitch, seat_roll = sensors.pitch_roll(readings.seat_rot)
    privileged = jp.concatenate([
        state,
        rot_t @ readings.lin_vel,
        jp.array([
            height,
            info["riser"] / max(c.curriculum.kick_max, 0.01),
            info["mass"] / self._passenger_mass0,
            self.goal_distance(info, readings.pos[:2]) / 7.0,
            info["level"] / max(curriculum.num_levels(c.curriculum) - 1, 1),
            seat_pitch,
            seat_roll,
        ]),
        goal_body / 7.0,
        (jp.linalg.norm(readings.toe_force, axis=-1) > 1.0).astype(
            jp.float32
        ),
    ])
    return {"state": state, "privileged_state": privileged}

  def goal_distance(self, info, xy):
    f = self._field
    return navigation.lookup_distance(
        f.distance, f.origin, f.resolution, info["goal_index"], xy
    )

  def surface_height(self, riser, xy):
    """Height (m) of the stair surface under plan point `xy`."""
    centers = self.box_centers(riser)
    boxes = self._solid
    d = xy[None, :] - centers[:, :2]
    lx = boxes.cos * d[:, 0] + boxes.sin * d[:, 1]
    ly = -boxes.sin * d[:, 0] + boxes.cos * d[:, 1]
    inside = (jp.abs(lx) <= boxes.half[:, 0]) & (
        jp.abs(ly) <= boxes.half[:, 1]
    )
    top = scene.box_tops(self._solid_levels, self._solid_top_offset, riser)
    return jp.max(jp.where(inside, top, 0.0), initial=0.0)

  def box_centers(self, riser):
    return scene.box_centers(self.built, riser)

  def goal_center(self, goal_index: int) -> np.ndarray:
    """Plan centre (m) of the curriculum goal `goal_index`."""
    return self._goal_center[goal_index].copy()

  def quick_fall(self, info, data):
    """Tilt beyond the limit or a forbidden touch (checked every TG update)."""
    rot = data.xmat[self.ids.trunk]
    fell = rot[2, 2] < math.cos(math.radians(self._config.termination.max_tilt_deg))
    if self._config.termination.touch:
      fell = fell | self.touching(info["riser"], data.geom_xpos,
                                  data.geom_xmat)
    return fell

  def outcome(self, info, readings: sensors.Readings, action, data,
              fell_during=False, finite=True):
    """Reward terms, termination and episode flags of one control step.

    `fell_during`: a fall seen at an intermediate TG update of this step.
    `finite`: False if the physics diverged (NaN/inf state): the episode
    ends as a fall ("diverged") with the fall penalty, on the readings
    `_sanitize` made safe. `seat_pos` and `seat_wk` are what `finish_step`
    keeps in info for the next decision's comfort term.
    """
    c = self._config
    xy = readings.pos[:2]
    nav = self.nav_direction(info, xy)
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
    touched = self.touching(info["riser"], data.geom_xpos, data.geom_xmat)
    if c.termination.touch:
      fell = fell | touched
    b = self._bounds
    out_of_bounds = (xy[0] < b[0]) | (xy[0] > b[1]) | (xy[1] < b[2]) | (
        xy[1] > b[3]
    )
    diverged = ~jp.asarray(finite)
    fell = fell | out_of_bounds | diverged | fell_during
    success = arrival.arrived(c.arrival, held, in_goal, c.ctrl_dt) & ~fell
    timeout = (info["step"] >= self._episode_steps) & ~success & ~fell
    done = success | fell | timeout

    paper = rewards.paper_terms(
        c.reward, readings.lin_vel, ang_vel_world, nav, heading_error,
        success, fell, speed_scale=info["fade"]
    )
    goal_distance = self.goal_distance(info, xy)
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

  def seat_site(self, data):
    """World position (m) and unit z axis of the seat site (where the
    evaluator's seat_acc accelerometer sits), from its geom's pose."""
    rot = data.geom_xmat[self._seat_geom]
    return (data.geom_xpos[self._seat_geom] + rot @ self._seat_offset,
            rot @ self._seat_up)

  def touching(self, riser, geom_xpos, geom_xmat):
    """Trunk/chair/passenger touching stairs, floor or walls; legs walls."""
    body = touch.world_points(self._body_samples, geom_xpos, geom_xmat)
    hit = touch.touching(body, self._body_samples.radius,
                         self.box_centers(riser), self._solid, floor=True)
    if self._wall_centers.shape[0]:
      walls = jp.asarray(self._wall_centers)
      legs = touch.world_points(self._leg_samples, geom_xpos, geom_xmat)
      hit = hit | touch.touching(body, self._body_samples.radius, walls,
                                 self._walls, floor=False)
      hit = hit | touch.touching(legs, self._leg_samples.radius, walls,
                                 self._walls, floor=False)
    return hit

  # ------------------------------------------------------------------
  # Internals
  # ------------------------------------------------------------------

  def _make_physics(self, spec: stairs.StairSpec):
    c = self._config
    on_mjx = physics.resolve(c.backend) == "mjx"
    layout = None
    if c.physics_model == "training":
      model, layout = variant.load(spec, c.task, c.chair,
                                   sensors="none" if on_mjx else "toe")
    else:
      model, _ = scene.load(spec, c.task, sensors="mjcf" if on_mjx else "toe",
                            suspension=c.chair.suspension)
    model.opt.timestep = c.sim_dt
    return physics.make(c.backend, model, self.ids, c.lidar, impl=c.impl,
                        nthread=c.mujoco_threads, layout=layout)

  def scene_params(self, rng, cur: curriculum.State):
    """Riser (m), goal index, passenger mass (kg) for a curriculum state."""
    cc = self._config.curriculum
    p = curriculum.sample_scene(cc, cur.level, rng)
    return p.riser, curriculum.goal_index(cc, cur.level), p.mass, p.distance

  def start_qpos(self, rng, riser):
    """Home posture at the task's start, with position and yaw noise."""
    c = self._config
    start = self.built.start(c.task)
    k_xy, k_yaw = jax.random.split(rng)
    xy = jp.array([start.x, start.y]) + jax.random.uniform(
        k_xy, (2,), minval=-c.start.xy_noise, maxval=c.start.xy_noise
    )
    yaw = start.yaw + math.radians(c.start.yaw_noise_deg) * jax.random.uniform(
        k_yaw, (), minval=-1.0, maxval=1.0
    )
    z = self.surface_height(riser, xy) + self._stand_height
    qpos = jp.asarray(self._home_qpos)
    quat = jp.array([jp.cos(yaw / 2), 0.0, 0.0, jp.sin(yaw / 2)])
    return qpos.at[0:2].set(xy).at[2].set(z).at[3:7].set(quat)

  def mocap_pos(self, riser, goal_index):
    centers = self.box_centers(riser)
    goal_xy = jp.asarray(self._goal_center)[goal_index]
    goal_z = self.surface_height(riser, goal_xy) + 0.005
    mocap = jp.zeros((self.mj_model.nmocap, 3))
    mocap = mocap.at[jp.asarray(self.ids.box_mocap)].set(centers)
    return mocap.at[self.ids.goal_mocap].set(
        jp.concatenate([goal_xy, goal_z[None]])
    )

  def _reset_episode(self, rng, cur: curriculum.State, active=None,
                     table=None):
    """A new episode's (data, info, obs); `active` (bool) tells a backend
    which envs really restart (the others' results are discarded)."""
    data, info, readings = self._reset_state(rng, cur, active, table=table)
    return data, info, self.observe(info, readings)

  def _reset_state(self, rng, cur: curriculum.State, active=None,
                   lidar=True, table=None):
    """A new episode's (data, info, readings); `lidar=False` leaves the
    rays to the caller (`physics.lidar`); `table`: the population's level
    table the episode carries on (empty if None)."""
    k_scene, k_start, rng = jax.random.split(rng, 3)
    riser, goal_index, mass, distance = self.scene_params(k_scene, cur)
    qpos = self.start_qpos(k_start, riser)
    data = self.physics.reset(
        qpos, jp.asarray(self._home_ctrl, jp.float32),
        self.mocap_pos(riser, goal_index), mass, active,
    )
    readings = self.physics.readings(data, lidar)._replace(
        toe_force=jp.zeros((4, 3))
    )
    info = self.initial_info(rng, cur, riser, goal_index, mass, distance,
                             readings, table)
    return data, info, readings

  def initial_info(self, rng, cur, riser, goal_index, mass, distance,
                   readings, table=None) -> dict[str, Any]:
    """Episode-start info (also used by the CPU evaluator)."""
    if table is None:
      table = curriculum.empty_table(self._config.curriculum)
    phase = gait.init_phase(self._gait)
    targets = jp.asarray(self._stance, jp.float32)
    pitch, _ = sensors.pitch_roll(readings.rot)
    info = {
        "rng": rng,
        "step": jp.zeros((), jp.int32),
        "tg_step": jp.zeros((), jp.int32),
        "phase": phase,
        "residuals": jp.zeros((4, 3)),
        "targets": targets,
        "frequency": jp.full((4,), self._gait.frequency),
        "twist": jp.array([self._travel_sign, 0.0]),
        # The TG's arrival fade: the least `arrival_fade` seen so far.
        "fade": jp.ones(()),
        "held": jp.zeros((), jp.int32),  # decisions stood in the goal
        "pitch_filtered": pitch,
        # The seat's height and low-passed vertical velocity (m, m/s) for
        # the suspension's skyhook (`control` updates them where it is on);
        # the first control step fills them.
        "seat_z": jp.zeros(()),
        "seat_v_low": jp.zeros(()),
        # The trunk's velocity and the chair's low-passed acceleration (m/s,
        # m/s^2, world) for the horizontal slides' feed-forward, likewise.
        "trunk_vel": jp.zeros(3),
        "chair_acc_low": jp.zeros(3),
        "prev_action": jp.zeros(self._action_size),
        "prev_lin_vel": jp.zeros(3),
        "prev_toe_pos": readings.toe_pos,
        # Seat site positions of the last two decisions (m): Readings carry
        # none, so the first two decisions fill them (outcome ignores them
        # until then) and the Wk filter starts at rest.
        "seat_hist": jp.zeros((2, 3)),
        "seat_wk": comfort.wk_filter_init(),
        "riser": jp.asarray(riser, jp.float32),
        "goal_index": jp.asarray(goal_index, jp.int32),
        "goal_center": jp.asarray(self._goal_center, jp.float32)[goal_index],
        "goal_half": jp.asarray(self._goal_half, jp.float32)[goal_index],
        "mass": jp.asarray(mass, jp.float32),
        "distance": jp.asarray(distance, jp.float32),
        "level": cur.level,
        "history": cur.history,
        "count": cur.count,
        # The population's per-level outcomes (curriculum.Table), the same
        # in every env: `share_curriculum` pools them after each step.
        "cur_table": table,
        "episode_return": jp.zeros(()),
        "seat_max": jp.zeros(()),
        "truncation": jp.zeros(()),
        "time_out": jp.zeros(()),
    }
    info["goal_distance"] = self.goal_distance(info, readings.pos[:2])
    return info

  def _zero_metrics(self):
    names = rewards.PAPER_TERMS + rewards.SHAPING_TERMS
    m = {f"reward/{k}": jp.zeros(()) for k in names}
    for k in _EPISODE_KEYS:
      m[f"episode/{k}"] = jp.zeros(())
    for k in ("level", "riser", "distance", "mass"):
      m[f"curriculum/{k}"] = jp.zeros(())
    fresh = {"level": jp.zeros((), jp.int32),
             "cur_table": curriculum.empty_table(self._config.curriculum)}
    m.update({k: jp.zeros(()) for k in self._population_metrics(fresh)})
    m["seat/pitch"] = jp.zeros(())
    m["seat/roll"] = jp.zeros(())
    return m

  def _metrics(self, info, terms, out, done, success, ep_return):
    m = {f"reward/{k}": v for k, v in terms.items()}
    d = done.astype(jp.float32)
    values = {
        "done": d,
        "success": success.astype(jp.float32),
        "fall": out["fell"].astype(jp.float32),
        "touch": out["touched"].astype(jp.float32),
        "diverged": out["diverged"].astype(jp.float32),
        "timeout": out["timeout"].astype(jp.float32),
        "return": ep_return,
        "length": info["step"].astype(jp.float32) * self._config.ctrl_dt,
        "level": info["level"].astype(jp.float32),
        "riser": info["riser"],
        "distance": info["distance"],
        "mass": info["mass"],
        "seat_max_deg": jp.degrees(info["seat_max"]),
    }
    for k in _EPISODE_KEYS:
      m[f"episode/{k}"] = values[k] * (d if k != "done" else 1.0)
    m["curriculum/level"] = info["level"].astype(jp.float32)
    m["curriculum/riser"] = info["riser"]
    m["curriculum/distance"] = info["distance"]
    m["curriculum/mass"] = info["mass"]
    m.update(self._population_metrics(info))
    m["seat/pitch"] = out["seat_pitch"]
    m["seat/roll"] = out["seat_roll"]
    return m


  def _population_metrics(self, info) -> dict[str, jax.Array]:
    """What a reader needs to see the curriculum work (a mean level
    saturates below the top once envs revisit lower levels): the share of
    envs on each level and at the top, the table's success rate per level
    and at the top, its episodes at the top, and the frontier."""
    cc = self._config.curriculum
    n = curriculum.num_levels(cc)
    table = info["cur_table"]
    rate = curriculum.success_rate(table)
    level = info["level"]
    m = {
        "curriculum/top_share": (level == n - 1).astype(jp.float32),
        "curriculum/top_success": rate[n - 1],
        "curriculum/top_episodes": table.episodes[n - 1],
        "curriculum/frontier": curriculum.frontier(cc, table).astype(
            jp.float32),
    }
    for i in range(n):
      m[f"curriculum/share_L{i}"] = (level == i).astype(jp.float32)
      m[f"curriculum/success_L{i}"] = rate[i]
    return m


def streams_wk(ctrl_dt: float) -> bool:
  """Whether the streaming Wk filter runs at the decision rate."""
  return 1.0 / ctrl_dt >= comfort.STREAM_MIN_RATE_HZ * (1 - 1e-9)


def _seat_in_geom(model: mujoco.MjModel, ids: scene.Ids):
  """(geom, offset (3,) m, z axis (3,)): the seat site in the frame of a
  geom on its body. Every backend's data carry geom poses (CpuSim's view has
  no body xpos), so the env finds the site from them."""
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


def physics_finite(data, readings: sensors.Readings):
  """False once the physics state or a reading is NaN or infinite."""
  leaves = [data.qpos, data.qvel] + list(readings)
  return jp.all(jp.array([jp.all(jp.isfinite(x)) for x in leaves]))


def _sanitize(readings: sensors.Readings, finite) -> sensors.Readings:
  """Readings with non-finite values replaced (an upright pose at rest), so
  a diverged step yields finite observations, rewards and metrics."""
  safe = sensors.Readings(*[jp.zeros_like(x) for x in readings])._replace(
      rot=jp.eye(3), seat_rot=jp.eye(3)
  )
  return jax.tree_util.tree_map(
      lambda x, s: jp.where(finite, x, s), readings, safe
  )


def _strong(tree):
  """Drops weak types so reset and step outputs have identical dtypes."""
  return jax.tree_util.tree_map(lambda x: jp.asarray(x, dtype=x.dtype), tree)


_EPISODE_KEYS = ("done", "success", "fall", "touch", "diverged", "timeout",
                 "return", "length", "level", "riser", "distance", "mass",
                 "seat_max_deg")

