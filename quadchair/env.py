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
env composes its parts, each in its own module:

  arena.Arena             staircase, goals and navigation fields, start pose
                          (shaped_arena: turning staircases in a mix)
  control.ControlLaw      action -> actuator targets: TG, IK, chair rule
  observation.observe     policy and critic observations
  outcome.Judge           reward terms, termination, touch checks
  episode_metrics         what each step logs in `State.metrics`

and keeps the Brax interface, the step's order and the episode's info.
The per-decision functions (`control`, `quick_fall`, `finish_step`,
`initial_info`, `observe`) are public and backend-free: the CPU MuJoCo
evaluator calls the same ones (`cpu_sim.Controller`).
"""

from typing import Any

from brax.envs.base import State
import jax
import jax.numpy as jp
import ml_collections
import numpy as np

from quadchair import arrival
from quadchair import chair
from quadchair import comfort
from quadchair import control
from quadchair import curriculum
from quadchair import episode_metrics
from quadchair import gait
from quadchair import kinematics
from quadchair import observation
from quadchair import outcome
from quadchair import physics
from quadchair import posture
from quadchair import rewards
from quadchair import scene
from quadchair import sensors
from quadchair import shaped_arena
from quadchair import stair_mix
from quadchair import stairs
from quadchair import variant

TASKS = ("ascent", "descent")


def default_config(task: str = "ascent") -> ml_collections.ConfigDict:
  """Environment config; `task` is "ascent" or "descent"."""
  c = ml_collections.ConfigDict()
  c.task = task
  c.stairs = ml_collections.ConfigDict(
      dict(vars(stairs.scene_spec("stairs")))
  )
  # Staircases drawn per episode in place of `stairs` alone (stair_mix):
  # straight flights of its length, no longer nor wider than it.
  c.mix = stair_mix.default_config()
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
  if c.reward.scales.comfort and not outcome.streams_wk(c.ctrl_dt):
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
  """The staircase (and a mix's) must build, and its tallest riser (the
  curriculum's, the staircase's own or the mix's) lie within the legs'
  reach: the TG's swing apex plus the residual."""
  try:
    spec = scene.spec_from(c.stairs.to_dict())
  except stairs.StairError as e:
    raise ValueError(f"env.stairs: {e}") from None
  tallest = tallest_riser(c, spec)
  reach = c.gait.height + c.gait.residual_scale
  if tallest > reach + 1e-9:
    raise ValueError(
        f"a {tallest:g} m riser (env.curriculum.kick_max + top_riser_above,"
        f" env.stairs.riser or env.mix.max_riser) is above the legs' reach,"
        f" env.gait.height + residual_scale = {reach:g} m: lower the riser")
  if c.curriculum.by_stairs and not stair_mix.active(c.mix):
    raise ValueError(
        "env.curriculum.by_stairs keeps a table row per staircase of a mix:"
        " name the staircases in env.mix.stairs, or set by_stairs=False")
  if stair_mix.active(c.mix) and c.physics_model == "training":
    raise ValueError(
        "env.physics_model=training plans its broadphase on one layout of"
        " the boxes, and env.mix slides them: use env.physics_model=full")
  try:
    spec.replace(riser=max(spec.riser, tallest),
                 max_riser=max(spec.max_riser, tallest))
  except stairs.StairError as e:
    raise ValueError(f"env.stairs: {e}") from None


def tallest_riser(c, spec: stairs.StairSpec) -> float:
  """The tallest riser (m) the env will raise its boxes to: the
  curriculum's, the staircase's own, or its mix's (StairError for a mix
  that cannot be built)."""
  tallest = max(curriculum.max_riser(c.curriculum), spec.riser)
  if stair_mix.active(c.mix):
    mix = stair_mix.entries(c.mix, spec, c.curriculum.kick_max)
    tallest = max(tallest, stair_mix.max_riser(
        mix, curriculum.max_riser(c.curriculum)))
  return tallest


class StairEnv:
  """Brax-style environment for one robot; see the module docstring."""

  def __init__(self, config: ml_collections.ConfigDict | None = None):
    c = default_config() if config is None else config
    check_config(c)
    self._config = c
    self._travel_sign = -1.0 if c.task == "descent" else 1.0
    self._gait = gait.GaitParams.from_config(c.gait)
    self._action_size = gait.action_size(self._gait)
    self._n_substeps = int(round(c.tg_dt / c.sim_dt))
    self._n_tg = int(round(c.ctrl_dt / c.tg_dt))
    self._episode_steps = int(round(c.episode_length_s / c.ctrl_dt))

    spec = scene.spec_from(c.stairs.to_dict())
    tallest = tallest_riser(c, spec)  # the tallest it will see
    if spec.riser < tallest:
      spec = spec.replace(riser=tallest,
                          max_riser=max(spec.max_riser, tallest))
    self._slide = stair_mix.active(c.mix)  # boxes and walls move per episode
    # A mix's turning staircases are laid into the model's box slots.
    layouts, self._slots = shaped_arena.for_env(c, spec, tallest)
    # The C MuJoCo model of this scene (the evaluator, trip and renderer
    # use it); the physics backend loads its own variant of the same MJCF.
    self.mj_model, built = scene.load(spec, c.task, sensors="mjcf+toe",
                                      suspension=c.chair.suspension,
                                      slide=self._slide, slots=self._slots)
    self.mj_model.opt.timestep = c.sim_dt
    self.ids = scene.Ids.resolve(self.mj_model, built)
    self.chair_plant = chair.plant(self.mj_model, self.ids.seat_body)
    self.geometry = kinematics.LegGeometry.from_model(self.mj_model)
    self.physics = self._make_physics(spec)

    # Episodes start in the (shifted) home stance.
    self._stance = control.stance_feet(c)
    home_qpos, self._home_ctrl = control.home_pose(
        c, self.mj_model, self.ids, self._stance, self.geometry)
    # Trunk origin above the walking surface in that stance (m).
    self._stand_height = c.stance_depth + stairs.TOE_RADIUS

    # The staircase, goals and start; the reward and termination on them.
    self.arena = shaped_arena.arena(c, built, layouts, self.ids,
                                    self.mj_model.nmocap, home_qpos,
                                    self._stand_height)
    self.judge = outcome.Judge(c, self.mj_model, self.ids, self.arena,
                               self._travel_sign, self._episode_steps)
    # The action -> actuator targets at each TG update.
    self.control_law = control.ControlLaw(
        c, self.mj_model, self.ids, self.arena, self.geometry,
        self.chair_plant, self._stance)
    # kg, the model's passenger: the scale of the observed mass.
    self._passenger_mass0 = float(self.mj_model.body_mass[self.ids.passenger])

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
  def table_rows(self) -> int:
    """Rows of the curriculum's table: one per staircase of the mix where
    it is kept per staircase (`curriculum.by_stairs`), else 0 (one)."""
    return episode_metrics.table_rows(self._config)

  def empty_table(self) -> curriculum.Table:
    """The curriculum table of a population with no episodes yet."""
    return curriculum.empty_table(self._config.curriculum, self.table_rows)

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
    metrics = episode_metrics.zeros(self._config)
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
                               sense=i == last, **self._shaped(info))
      info = {**info, **updates, "tg_step": info["tg_step"] + 1}
      return (data, info, fell | self.judge.quick_fall(info, data)), None

    (data, info, fell), _ = jax.lax.scan(
        tg_update, (data, info, jp.zeros((), bool)), jp.arange(self._n_tg)
    )
    # The rays are cast once, on the data each env keeps (stepped, or reset
    # where the episode ended), instead of on both.
    readings = self.physics.readings(data, lidar=False, **self._shaped(info))
    info, readings, finite = self.begin_finish(info, readings, data)
    seen = info  # what this decision's observation reads
    out, info = self.conclude(info, readings, action, data, fell, finite)
    done, success = out["done"], out["success"]
    metrics = episode_metrics.of_step(c, info, out)

    # Curriculum, then automatic reset of finished episodes.
    rng, key_reset = jax.random.split(info["rng"])
    # Where the table is kept per staircase, the next staircase is drawn
    # first and its level from that staircase's row.
    kind = (stair_mix.draw_kind(self.arena.mix,
                                jax.random.fold_in(key_reset, 2))
            if self.table_rows else None)
    cur = curriculum.State(info["level"], info["history"], info["count"])
    cur = curriculum.advance(c.curriculum, cur, info["cur_table"], done,
                             success, jax.random.fold_in(key_reset, 1),
                             counted=info["cut"] == 0, stairs=kind)
    info = {**info, "rng": rng}
    r_data, r_info, r_readings = self._reset_state(
        key_reset, cur, active=done, lidar=False, table=info["cur_table"],
        kind=kind)
    keep = {"truncation", "time_out", "cut"}
    select = lambda a, b: jp.where(done, a, b)
    data = jax.tree_util.tree_map(select, r_data, data)
    readings = jax.tree_util.tree_map(select, r_readings, readings)
    now = {"stairs": select(r_info["stairs"], info["stairs"])}
    readings = readings._replace(
        lidar=self.physics.lidar(data, **self._shaped(now)))
    obs = self.observe(
        {k: jax.tree_util.tree_map(select, r_info[k], v)
         for k, v in seen.items()}, readings)
    info = {
        k: (v if k in keep else jax.tree_util.tree_map(select, r_info[k], v))
        for k, v in info.items()
    }
    return _strong(
        State(data, obs, out["reward"], done.astype(jp.float32), metrics,
              info)
    )

  def share_curriculum(self, state: State, axis_name=None) -> State:
    """Pools the episodes that ended in this step of a batch of envs
    ([envs, ...], and over `axis_name`'s devices) into the level table each
    env carries, so every reset draws from the population's outcomes (the
    trainer calls it after each vmapped `step`)."""
    m = state.metrics
    level = jp.round(m["episode/level"]).astype(jp.int32)  # ended episodes'
    counted = (state.done > 0) & (state.info["cut"] == 0)
    kind = (episode_metrics.ended_stairs(self._config, m) if self.table_rows
            else None)
    table = curriculum.share(self._config.curriculum, state.info["cur_table"],
                             level, counted, m["episode/success"], axis_name,
                             stairs=kind)
    return state.replace(info={**state.info, "cur_table": table})

  def stagger(self, state: State, rng: jax.Array) -> State:
    """`state` (one env, just reset) with its episode's time limit drawn
    uniformly from 1 decision to the full limit: the trainer staggers a
    fresh population this way (legged_gym's `init_at_random_ep_len`), so
    its envs do not all reach the same phase of their episodes together.
    The time-out of such a shortened episode is flagged `cut` and left out
    of the curriculum's table."""
    limit = jax.random.randint(rng, (), 1, self._episode_steps + 1)
    return state.replace(info={**state.info, "limit": limit})

  # ------------------------------------------------------------------
  # One decision, shared with the CPU evaluator (cpu_sim.Controller)
  # ------------------------------------------------------------------

  def control(self, info, pos, rot, action, fb: chair.Feedback):
    """(ctrl (nu,), info updates) for `action` at one TG update, given the
    trunk pose (world) and the chair's measurements (`control.ControlLaw`).
    """
    return self.control_law(info, pos, rot, action, fb)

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
    finite = outcome.physics_finite(data, readings)
    return info, outcome.sanitize(readings, finite), finite

  def conclude(self, info, readings: sensors.Readings, action, data, fell,
               finite):
    """(outcome, info for the next decision) after `begin_finish`."""
    return self.judge.conclude(info, readings, action, data, fell, finite)

  def observe(self, info, readings: sensors.Readings):
    """Policy ("state") and critic ("privileged_state") observations."""
    return observation.observe(self._config, self.arena, self._gait,
                               self._passenger_mass0, info, readings)

  def scene_params(self, rng, cur: curriculum.State, kind=None):
    """The staircase (a stair_mix.Draw: its riser from the curriculum; the
    mix's entry `kind`, drawn if None), the goal index, passenger mass (kg)
    and goal distance (m) for a curriculum state."""
    cc = self._config.curriculum
    p = curriculum.sample_scene(cc, cur.level, rng)
    flight = self.arena.flight(p.riser, jax.random.fold_in(rng, 2), kind)
    return flight, curriculum.goal_index(cc, cur.level), p.mass, p.distance

  def initial_info(self, rng, cur, flight: stair_mix.Draw, goal_index, mass,
                   distance, readings, table=None) -> dict[str, Any]:
    """Episode-start info (also used by the CPU evaluator)."""
    if table is None:
      table = self.empty_table()
    info = {
        **self.control_law.initial_info(readings),
        **self.judge.initial_info(readings, self._action_size),
        **self.arena.episode_info(flight, goal_index),
        "rng": rng,
        "step": jp.zeros((), jp.int32),
        # Decisions this episode may last (`stagger` shortens the first).
        "limit": jp.asarray(self._episode_steps, jp.int32),
        "tg_step": jp.zeros((), jp.int32),
        "mass": jp.asarray(mass, jp.float32),
        "distance": jp.asarray(distance, jp.float32),
        "level": cur.level,
        "history": cur.history,
        "count": cur.count,
        # The population's per-level outcomes (curriculum.Table), the same
        # in every env: `share_curriculum` pools them after each step.
        "cur_table": table,
    }
    info["goal_distance"] = self.arena.goal_distance(info, readings.pos[:2])
    return info

  # The judge's and the arena's functions that docs name on the env.

  def quick_fall(self, info, data):
    """Tilt beyond the limit or a forbidden touch (`Judge.quick_fall`)."""
    return self.judge.quick_fall(info, data)

  def touching(self, flight, geom_xpos, geom_xmat):
    """A forbidden touch on staircase `flight` (`Judge.touching`)."""
    return self.judge.touching(flight, geom_xpos, geom_xmat)

  def seat_site(self, data):
    """Seat site position (m) and z axis (`Judge.seat_site`)."""
    return self.judge.seat_site(data)

  def start_qpos(self, rng, flight):
    """An episode's start posture (`Arena.start_qpos`)."""
    return self.arena.start_qpos(rng, flight)

  def surface_height(self, flight, xy):
    """Stair surface height (m) under `xy` (`Arena.surface_height`)."""
    return self.arena.surface_height(flight, xy)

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
                            suspension=c.chair.suspension, slide=self._slide,
                            slots=self._slots)
    model.opt.timestep = c.sim_dt
    shaped = (np.concatenate([self.ids.box_geoms, self.ids.wall_geoms])
              if self._slots is not None else ())
    return physics.make(c.backend, model, self.ids, c.lidar, impl=c.impl,
                        nthread=c.mujoco_threads, layout=layout,
                        shaped_geoms=shaped)

  def _shaped(self, info):
    """The physics' per-env box sizes of the episode's staircase
    (`info["stairs"]`); none where the model's boxes are its own."""
    if self._slots is None:
      return {}
    return {"geom_size": self.arena.geom_size(info["stairs"])}

  def _reset_episode(self, rng, cur: curriculum.State, active=None,
                     table=None):
    """A new episode's (data, info, obs); `active` (bool) tells a backend
    which envs really restart (the others' results are discarded)."""
    data, info, readings = self._reset_state(rng, cur, active, table=table)
    return data, info, self.observe(info, readings)

  def _reset_state(self, rng, cur: curriculum.State, active=None,
                   lidar=True, table=None, kind=None):
    """A new episode's (data, info, readings); `lidar=False` leaves the
    rays to the caller (`physics.lidar`); `table`: the population's level
    table the episode carries on (empty if None); `kind`: the mix's entry
    (drawn if None)."""
    k_scene, k_start, rng = jax.random.split(rng, 3)
    flight, goal_index, mass, distance = self.scene_params(k_scene, cur,
                                                           kind)
    qpos = self.arena.start_qpos(k_start, flight)
    shaped = self._shaped({"stairs": flight.kind})
    if shaped:
      shaped["mocap_quat"] = self.arena.mocap_quat(flight)
    data = self.physics.reset(
        qpos, jp.asarray(self._home_ctrl, jp.float32),
        self.arena.mocap_pos(flight, goal_index), mass, active, **shaped,
    )
    shaped.pop("mocap_quat", None)
    readings = self.physics.readings(data, lidar, **shaped)._replace(
        toe_force=jp.zeros((4, 3))
    )
    info = self.initial_info(rng, cur, flight, goal_index, mass, distance,
                             readings, table)
    return data, info, readings



def _strong(tree):
  """Drops weak types so reset and step outputs have identical dtypes."""
  return jax.tree_util.tree_map(lambda x: jp.asarray(x, dtype=x.dtype), tree)
