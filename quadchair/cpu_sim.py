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

from quadchair import curriculum
from quadchair import env as env_lib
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


class CpuSim:
  """One robot in C MuJoCo; `reset` then `step(action)` like the env."""

  def __init__(self, config, env: env_lib.StairEnv | None = None):
    self.env = env or env_lib.StairEnv(config)
    e = self.env
    self.config = e.config
    self.model = copy.deepcopy(e.mj_model)  # MuJoCo sensors stay enabled
    self.data = mujoco.MjData(self.model)
    self.ids = e.ids
    self._mass0 = self.model.body_mass.copy()
    self._inertia0 = self.model.body_inertia.copy()
    self._n_tg = int(round(e.config.ctrl_dt / e.config.tg_dt))
    self._n_sub = int(round(e.config.tg_dt / e.config.sim_dt))
    self._control = jax.jit(e.control)
    self._quick_fall = jax.jit(e.quick_fall)
    self._finish = jax.jit(e.finish_step)
    self._scene = jax.jit(e.scene_params)
    self._start = jax.jit(e.start_qpos)
    self._mocap = jax.jit(e.mocap_pos)
    self._initial = jax.jit(e.initial_info)
    self._observe = jax.jit(e.observe)
    self.info = None
    self.obs = None
    self.last_readings = None  # Readings after the latest reset or step

  def readings(self) -> sensors.Readings:
    r = sensors.from_mujoco(self.model, self.data, self.ids,
                            self.config.lidar)
    return sensors.Readings(*[np.asarray(x, np.float32) for x in r])

  def reset(self, rng, level: int = 0, overrides: dict | None = None):
    """Starts an episode at curriculum `level` (ignored without curriculum).

    `overrides` may fix "riser" (m), "mass" (kg) or "goal_index" instead of
    the level's values. Returns the first observation.
    """
    k_scene, k_start, k_info = jax.random.split(rng, 3)
    cur = curriculum.State(jp.int32(level), jp.int32(0), jp.int32(0))
    riser, goal_index, mass, distance = self._scene(k_scene, cur)
    overrides = overrides or {}
    riser = jp.float32(overrides.get("riser", riser))
    mass = jp.float32(overrides.get("mass", mass))
    goal_index = jp.int32(overrides.get("goal_index", goal_index))
    m, d = self.model, self.data
    m.body_mass[:] = self._mass0
    m.body_inertia[:] = self._inertia0
    scene.set_passenger_mass(m, self.ids, float(mass))
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[:] = np.asarray(self._start(k_start, riser))
    d.qvel[:] = 0.0
    d.mocap_pos[:] = np.asarray(self._mocap(riser, goal_index))
    mujoco.mj_forward(m, d)
    readings = self.readings()._replace(toe_force=np.zeros((4, 3), np.float32))
    self.last_readings = readings
    self.info = self._initial(k_info, cur, riser, goal_index, mass, distance,
                              readings)
    self.obs = self._observe(self.info, readings)
    return self.obs

  def step(self, action):
    """One policy decision. Returns (obs, outcome dict, info)."""
    m, d = self.model, self.data
    info = self.info
    fell = np.zeros((), bool)
    action = jp.asarray(action, jp.float32)
    trunk = self.ids.trunk
    for _ in range(self._n_tg):
      ctrl, updates = self._control(
          info, np.float32(d.xpos[trunk]),
          np.float32(d.xmat[trunk]).reshape(3, 3), action,
      )
      d.ctrl[:] = np.asarray(ctrl)
      for _ in range(self._n_sub):
        mujoco.mj_step(m, d)
      info = {**info, **updates, "tg_step": info["tg_step"] + 1}
      fell = fell | self._quick_fall(info, view(d))
    readings = self.readings()
    self.last_readings = readings
    obs, out, info = self._finish(info, readings, action, view(d), fell)
    self.info, self.obs = info, obs
    return obs, out, info
