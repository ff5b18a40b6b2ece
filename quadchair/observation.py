"""What the policy and the critic see after each decision.

`observe` maps one decision's sensor readings and the episode's info to the
asymmetric observation dict: "state" for the policy (what the robot's own
sensors give: TG state, LiDAR, IMU, toe forces, joints, the navigation's
command) and "privileged_state" for the critic (state plus what only the
simulator knows: body velocity, height above the stairs, the curriculum's
riser, mass, goal and level, the seat's attitude, foot contacts). The MJX env
and the CPU MuJoCo evaluator call the same function.
"""

import jax.numpy as jp
import ml_collections

from quadchair import arena as arena_lib
from quadchair import curriculum
from quadchair import gait
from quadchair import navigation
from quadchair import sensors

GRAVITY = 9.81  # m/s^2
FORCE_SCALE = 1.0 / 1000.0  # N -> observation units


def observe(c: ml_collections.ConfigDict, arena: arena_lib.Arena,
            gait_params: gait.GaitParams, passenger_mass0: float, info,
            readings: sensors.Readings) -> dict:
  """Policy ("state") and critic ("privileged_state") observations.

  `c`: the env config; `passenger_mass0`: the model's passenger mass (kg),
  the scale of the observed mass.
  """
  rot_t = readings.rot.T
  acc_world = (readings.lin_vel - info["prev_lin_vel"]) / c.ctrl_dt
  proper = acc_world + jp.array([0.0, 0.0, GRAVITY])
  gravity_body = rot_t @ jp.array([0.0, 0.0, -1.0])
  toe_body = jp.einsum("ij,lj->li", rot_t, readings.toe_force)
  lidar = readings.lidar / c.lidar.max_range
  yaw = sensors.yaw_of(readings.rot)
  xy = readings.pos[:2]
  twist = navigation.body_twist(arena.nav_direction(info, xy),
                                yaw)
  state = jp.concatenate([
      (info["residuals"] / gait_params.residual_scale).reshape(-1),
      info["targets"].reshape(-1),
      lidar,
      rot_t @ proper / GRAVITY,
      readings.ang_vel_body,
      gravity_body,
      toe_body.reshape(-1) * FORCE_SCALE,
      readings.joint_pos,
      readings.joint_vel * 0.1,
      info["frequency"] - gait_params.frequency,
      gait.phase_features(info["phase"]),
      twist * info["fade"],  # the navigation's command, fading at the goal
  ])
  goal_rel = info["goal_center"] - xy
  goal_body = jp.array([
      jp.cos(yaw) * goal_rel[0] + jp.sin(yaw) * goal_rel[1],
      -jp.sin(yaw) * goal_rel[0] + jp.cos(yaw) * goal_rel[1],
  ])
  height = readings.pos[2] - arena.surface_height(arena.flight_of(info), xy)
  seat_pitch, seat_roll = sensors.pitch_roll(readings.seat_rot)
  privileged = jp.concatenate([
      state,
      rot_t @ readings.lin_vel,
      jp.array([
          height,
          info["riser"] / max(c.curriculum.kick_max, 0.01),
          info["mass"] / passenger_mass0,
          arena.goal_distance(info, xy) / 7.0,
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
