"""The control law (quadchair.control): action -> actuator targets."""

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

from quadchair import chair
from quadchair import control
from quadchair import env as env_lib
from quadchair import kinematics
from quadchair import sensors


@pytest.fixture(scope="module")
def env():
  c = env_lib.default_config("ascent")
  c.backend = "mujoco"
  c.mujoco_threads = 1
  c.lidar.num_azimuth = 2
  c.lidar.layers_deg = (0.0,)
  return env_lib.StairEnv(c)


@pytest.fixture(scope="module")
def start(env):
  """(info, data) of a reset episode, as C MuJoCo data."""
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))
  d = mujoco.MjData(env.mj_model)
  d.qpos[:] = np.asarray(state.pipeline_state.qpos)
  mujoco.mj_forward(env.mj_model, d)
  return state.info, d


def _law(env, start, info, action):
  _, d = start
  trunk = env.ids.trunk
  return env.control_law(info, jp.asarray(d.xpos[trunk]),
                         jp.asarray(d.xmat[trunk]).reshape(3, 3), action,
                         chair.feedback(d, env.chair_plant))


def test_home_pose_refuses_a_stance_out_of_reach(env):
  c = env_lib.default_config("ascent")
  c.stance_depth = 2.0  # m below the hips: past the legs' length
  with pytest.raises(ValueError, match="stance_depth=2.0 put the feet"):
    control.home_pose(c, env.mj_model, env.ids, control.stance_feet(c),
                      env.geometry)


def test_faded_out_the_legs_hold_the_home_pose(env, start):
  """In the goal (fade 0) TG and residuals vanish whatever the action: the
  leg targets are the stance's IK, the home pose's PD targets."""
  info = {**start[0], "fade": jp.zeros(()), "tg_step": jp.asarray(40)}
  action = jp.full((env.action_size,), 0.9)
  ctrl, updates = _law(env, start, info, action)
  legs = env.ids.leg_act.reshape(-1)
  home = env._home_ctrl  # pylint: disable=protected-access
  np.testing.assert_allclose(np.asarray(ctrl)[legs], home[legs], atol=1e-5)
  np.testing.assert_allclose(updates["targets"], env.stance, atol=1e-6)
  assert float(updates["fade"]) == 0.0


def test_the_action_moves_the_feet_and_the_law_keeps_its_own_info(env, start):
  """Walking to the top goal (the first one lies around the start, where
  the TG has faded out), the action moves the feet through the IK."""
  top = len(env.arena.goal_halves) - 1
  info = {**start[0], "tg_step": jp.asarray(40), "goal_index": jp.asarray(top),
          "goal_center": env.arena.goal_at(top, env.arena.flight_of(start[0])),
          "goal_half": jp.asarray(env.arena.goal_halves[top], jp.float32)}
  still, _ = _law(env, start, info, jp.zeros(env.action_size))
  pushed, updates = _law(env, start, info,
                         jp.full((env.action_size,), 0.9))
  legs = env.ids.leg_act.reshape(-1)
  assert np.abs(np.asarray(pushed)[legs] - np.asarray(still)[legs]).max() > 0.01
  q, ok = kinematics.inverse(updates["targets"], env.geometry)
  assert bool(np.all(ok))
  np.testing.assert_allclose(np.asarray(pushed)[env.ids.leg_act[:, 3]],
                             q[:, 2], atol=1e-6)
  own = env.control_law.initial_info(
      sensors.Readings(*[None] * len(sensors.Readings._fields))._replace(
          rot=jp.eye(3)))
  assert set(updates) <= set(own)
  for k, v in updates.items():
    assert jp.shape(v) == jp.shape(own[k]), k
