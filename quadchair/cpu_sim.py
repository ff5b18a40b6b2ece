"""The stair task in C MuJoCo, driven by the MJX env's own control code.

`CpuSim` steps `mujoco.mj_step` on the same MJCF and calls the very functions
`StairEnv.step` composes -- `control` (TG, residuals, IK, chair rule),
`quick_fall`, `finish_step` (observation, reward, termination) and the reset
helpers -- jitted on the CPU. Only the physics engine differs, so a policy
that works in one simulator and not the other shows a physics gap, not a
code drift.
"""

import copy
from typing import NamedTuple

import jax
import jax.numpy as jp
import mujoco
import numpy as np

from quadchair import chair
from quadchair import curriculum
from quadchair import env as env_lib
from quadchair import physics
from quadchair import scene
from quadchair import sensors


class DataView(NamedTuple):
  """The MjData fields the shared env functions read, MJX-shaped."""

  qpos: np.ndarray
  qvel: np.ndarray
  xmat: np.ndarray  # (nbody, 3, 3)
  geom_xpos: np.ndarray
  geom_xmat: np.ndarray  # (ngeom, 3, 3)


def view(d: mujoco.MjData) -> DataView:
  f32 = lambda x: np.asarray(x, np.float32)
  return DataView(
      f32(d.qpos), f32(d.qvel), f32(d.xmat).reshape(-1, 3, 3),
      f32(d.geom_xpos), f32(d.geom_xmat).reshape(-1, 3, 3),
  )


class Controller:
  """The env's control code, jitted for the CPU, driving any C MuJoCo data.

  One decision (`decide`) is exactly `StairEnv.step`'s loop: per TG update
  `control` -> `physics_step()` x substeps -> `quick_fall`, then
  `finish_step`. CpuSim and the trip's climb both use it; only who steps
  the physics (and records it) differs.
  """

  def __init__(self, env: env_lib.StairEnv):
    c = env.config
    self.env = env
    self.n_tg = int(round(c.ctrl_dt / c.tg_dt))
    self.n_sub = int(round(c.tg_dt / c.sim_dt))
    self.control = jax.jit(env.control)
    self.quick_fall = jax.jit(env.quick_fall)
    self.finish = jax.jit(env.finish_step)
    self.initial = jax.jit(env.initial_info)
    self.observe = jax.jit(env.observe)

  def readings(self, model, data, ids) -> sensors.Readings:
    r = sensors.from_mujoco(model, data, ids, self.env.config.lidar)
    return sensors.Readings(*[np.asarray(x, np.float32) for x in r])

  def decide(self, info, model, data, action, physics_step):
    """One policy decision; returns (obs, outcome, info, readings)."""
    ids = self.env.ids
    fell = np.zeros((), bool)
    action = jp.asarray(action, jp.float32)
    trunk = ids.trunk
    for _ in range(self.n_tg):
      ctrl, updates = self.control(
          info, np.float32(data.xpos[trunk]),
          np.float32(data.xmat[trunk]).reshape(3, 3), action,
          chair.Feedback(*map(np.float32,
                              chair.feedback(data, self.env.chair_plant))),
      )
      data.ctrl[:] = np.asarray(ctrl)
      for _ in range(self.n_sub):
        physics_step()
      info = {**info, **updates, "tg_step": info["tg_step"] + 1}
      fell = fell | self.quick_fall(info, view(data))
    readings = self.readings(model, data, ids)
    obs, out, info = self.finish(info, readings, action, view(data), fell)
    return obs, out, info, readings


class CpuSim:
  """One robot in C MuJoCo; `reset` then `step(action)` like the env."""

  def __init__(self, config, env: env_lib.StairEnv | None = None):
    self.env = env or env_lib.StairEnv(config)
    e = self.env
    self.config = e.config
    self.model = copy.deepcopy(e.mj_model)  # MuJoCo sensors stay enabled
    physics.disable_autoreset(self.model)  # a blow-up ends as "diverged"
    self.data = mujoco.MjData(self.model)
    self.ids = e.ids
    self._mass0 = self.model.body_mass.copy()
    self._inertia0 = self.model.body_inertia.copy()
    self.controller = Controller(e)
    self._scene = jax.jit(e.scene_params)
    self._start = jax.jit(e.start_qpos)
    self._mocap = jax.jit(e.arena.mocap_pos)
    self.info = None
    self.obs = None
    self.last_readings = None  # Readings after the latest reset or step

  def readings(self) -> sensors.Readings:
    return self.controller.readings(self.model, self.data, self.ids)

  def reset(self, rng, level: int = 0, overrides: dict | None = None):
    """Starts an episode at curriculum `level` (ignored without curriculum).

    `overrides` may fix "riser" (m), "mass" (kg) or "goal_index" instead of
    the level's values. Returns the first observation.
    """
    k_scene, k_start, k_info = jax.random.split(rng, 3)
    cur = curriculum.State(jp.int32(level), jp.int32(0), jp.int32(0))
    flight, goal_index, mass, distance = self._scene(k_scene, cur)
    overrides = overrides or {}
    flight = flight._replace(
        riser=jp.float32(overrides.get("riser", flight.riser)))
    mass = jp.float32(overrides.get("mass", mass))
    goal_index = jp.int32(overrides.get("goal_index", goal_index))
    m, d = self.model, self.data
    m.body_mass[:] = self._mass0
    m.body_inertia[:] = self._inertia0
    scene.set_passenger_mass(m, self.ids, float(mass))
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[:] = np.asarray(self._start(k_start, flight))
    d.qvel[:] = 0.0
    d.mocap_pos[:] = np.asarray(self._mocap(flight, goal_index))
    mujoco.mj_forward(m, d)
    readings = self.readings()._replace(toe_force=np.zeros((4, 3), np.float32))
    self.last_readings = readings
    self.info = self.controller.initial(k_info, cur, flight, goal_index,
                                        mass, distance, readings)
    self.obs = self.controller.observe(self.info, readings)
    return self.obs

  def step(self, action, after_physics=None):
    """One policy decision. Returns (obs, outcome dict, info).

    `after_physics(data)`, if given, runs after every physics step (a
    recorder: the evaluator samples the seat's acceleration with it).
    """
    m, d = self.model, self.data

    def physics_step():
      mujoco.mj_step(m, d)
      if after_physics is not None:
        after_physics(d)

    obs, out, info, readings = self.controller.decide(
        self.info, m, d, action, physics_step)
    self.last_readings = readings
    self.info, self.obs = info, obs
    return obs, out, info
