"""What the robot senses, read the same way from MJX and from CPU MuJoCo.

`Readings` holds the raw physical quantities of one control step. The MJX env
fills it with `from_mjx`, the CPU evaluator with `from_mujoco`; everything
downstream (observation, reward, termination) is shared code, so the two
simulators can differ only in physics.

LiDAR: two hemispherical scanners (RS-Bpearl class) at hip height on the
trunk's sides. As in the reference (unity_reference.md 10.1) each sweeps a
downward fan in its sagittal plane, from rearward-down (azimuth 203 deg)
through straight down (270) to forward-down (336), with layers tilted
outward by 0 .. 30 deg. Rays see only scene geoms (group 0: stairs, floor,
walls), never the robot; a miss reads the maximum range, not 0.
"""

from typing import NamedTuple

import jax
import jax.numpy as jp
import ml_collections
import mujoco
from mujoco import mjx
import numpy as np

from quadchair import constants
from quadchair import scene


def lidar_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.enabled = True
  c.num_azimuth = 16  # rays per layer over [azimuth_min, azimuth_max]
  c.layers_deg = (0.0, 15.0, 30.0)  # outward tilt of each layer
  c.azimuth_min_deg = 203.0  # from +x towards +z in the sagittal plane
  c.azimuth_max_deg = 336.0
  c.max_range = 3.5  # m, the reference clip
  return c


def check_lidar(c) -> None:
  if not c.enabled:
    return
  if c.num_azimuth < 1 or len(c.layers_deg) < 1:
    raise ValueError(
        f"LiDAR with zero rays (num_azimuth={c.num_azimuth}, layers_deg="
        f"{tuple(c.layers_deg)}): set lidar.enabled=False or give rays"
    )
  if c.max_range <= 0:
    raise ValueError(f"lidar.max_range={c.max_range}: must be positive")
  if not c.azimuth_min_deg < c.azimuth_max_deg:
    raise ValueError("lidar.azimuth_min_deg must be below azimuth_max_deg")


def num_rays(c) -> int:
  return 2 * c.num_azimuth * len(c.layers_deg) if c.enabled else 0


def lidar_directions(c) -> np.ndarray:
  """(2, R, 3) unit ray directions in the trunk frame, [right, left]."""
  az = np.radians(
      np.linspace(c.azimuth_min_deg, c.azimuth_max_deg, c.num_azimuth)
  )
  tilt = np.radians(np.asarray(c.layers_deg, float))
  a, e = np.meshgrid(az, tilt, indexing="ij")
  a, e = a.reshape(-1), e.reshape(-1)
  out = []
  for side in (-1.0, 1.0):  # right scanner looks right (-y), left looks +y
    out.append(
        np.stack(
            [np.cos(e) * np.cos(a), side * np.sin(e), np.cos(e) * np.sin(a)],
            axis=-1,
        )
    )
  return np.stack(out)


class Readings(NamedTuple):
  """Raw state of one control step (world frame unless named _body)."""

  pos: jax.Array  # (3,) trunk origin
  rot: jax.Array  # (3, 3) trunk orientation, columns = body axes
  lin_vel: jax.Array  # (3,) trunk origin velocity
  ang_vel_body: jax.Array  # (3,) trunk angular velocity, body frame (gyro)
  joint_pos: jax.Array  # (12,) WALK_JOINTS
  joint_vel: jax.Array  # (12,)
  toe_force: jax.Array  # (4, 3) contact force on each toe
  toe_pos: jax.Array  # (4, 3) toe centres
  seat_rot: jax.Array  # (3, 3) seat orientation
  lidar: jax.Array  # (R,) distances (m), misses at max range
  chair_pos: jax.Array  # (8,) chair joint positions


def _lidar_world(rot, c):
  dirs = jp.asarray(lidar_directions(c))  # (2, R, 3)
  return jp.einsum("ij,srj->sri", rot, dirs)


def _toe_forces(geom1, geom2, force_world, toe_geoms):
  """Sums contact forces acting on each toe geom; (4, 3)."""
  toe = jp.asarray(toe_geoms)
  on2 = (geom2[None, :] == toe[:, None]).astype(force_world.dtype)
  on1 = (geom1[None, :] == toe[:, None]).astype(force_world.dtype)
  # The contact force acts on geom2 along +normal, on geom1 oppositely.
  return (on2 - on1) @ force_world


def lidar_mjx(m: mjx.Model, d: mjx.Data, ids: scene.Ids,
              lidar_cfg) -> jax.Array:
  """(R,) LiDAR distances (m) from an MJX Data, misses at max range."""
  if not lidar_cfg.enabled:
    return jp.zeros((0,))
  origins = d.site_xpos[jp.asarray(ids.lidar_sites)]  # (2, 3)
  dirs = _lidar_world(d.xmat[ids.trunk], lidar_cfg)
  group = tuple(int(g == constants.SCENE_GEOM_GROUP) for g in range(6))

  def cast(p, v):
    dist, _ = mjx.ray(m, d, p, v, geomgroup=group)
    return dist

  dist = jax.vmap(jax.vmap(cast, in_axes=(None, 0)), in_axes=(0, 0))(
      origins, dirs
  ).reshape(-1)
  return jp.where(
      (dist < 0) | (dist > lidar_cfg.max_range), lidar_cfg.max_range, dist
  )


def from_mjx(m: mjx.Model, d: mjx.Data, ids: scene.Ids, lidar_cfg,
             lidar: bool = True) -> Readings:
  """Readings from an MJX Data (one environment; vmap for a batch).

  `lidar=False` skips the ray casts (every ray reads the maximum range),
  for a caller that casts them later (`lidar_mjx`) on the data it keeps.
  """
  rot = d.xmat[ids.trunk]
  if lidar or not lidar_cfg.enabled:
    ranges = lidar_mjx(m, d, ids, lidar_cfg)
  else:
    ranges = jp.full((num_rays(lidar_cfg),), float(lidar_cfg.max_range))
  contact = d._impl.contact  # pylint: disable=protected-access
  force, idx = mjx._src.support.contact_force_dim(m, d, 3)  # pylint: disable=protected-access
  frame = contact.frame[idx]  # (n, 3, 3): rows = normal, tangents
  force_world = jp.einsum("nj,nji->ni", force[:, :3], frame)
  toe_force = _toe_forces(
      contact.geom1[idx], contact.geom2[idx], force_world, ids.toe_geoms
  )
  return Readings(
      pos=d.xpos[ids.trunk],
      rot=rot,
      lin_vel=d.qvel[0:3],
      ang_vel_body=d.qvel[3:6],
      joint_pos=d.qpos[jp.asarray(ids.walk_qpos)],
      joint_vel=d.qvel[jp.asarray(ids.walk_dof)],
      toe_force=toe_force,
      toe_pos=d.xpos[jp.asarray(ids.toe_bodies)],
      seat_rot=d.xmat[ids.seat_body],
      lidar=ranges,
      chair_pos=d.qpos[jp.asarray(ids.chair_qpos)],
  )


def toe_contact_addresses(m: mujoco.MjModel) -> list[int]:
  """sensordata addresses of the toe contact sensors (scene.load with
  sensors="mjcf+toe" or "toe"), LEGS order."""
  try:
    return [int(m.sensor(f"{g}_contact").adr[0]) for g in constants.TOE_GEOMS]
  except KeyError:
    raise ValueError(
        "this model has no toe contact sensors: load the scene with"
        ' scene.load(..., sensors="mjcf+toe")'
    ) from None


def from_mujoco(
    m: mujoco.MjModel, d: mujoco.MjData, ids: scene.Ids, lidar_cfg
) -> Readings:
  """Readings from CPU MuJoCo (numpy), the same quantities as `from_mjx`.

  Toe forces are MuJoCo's toe contact sensors (net contact force on each
  toe, world frame), so sensors must be enabled in `m`.
  """
  rot = d.xmat[ids.trunk].reshape(3, 3).copy()
  if lidar_cfg.enabled:
    dirs = np.einsum("ij,srj->sri", rot, lidar_directions(lidar_cfg))
    group = np.array(
        [int(g == constants.SCENE_GEOM_GROUP) for g in range(6)], np.uint8
    )
    n = dirs.shape[1]
    dist = np.empty((2, n))
    geomid = np.empty(n, np.int32)
    for s, site in enumerate(ids.lidar_sites):
      mujoco.mj_multiRay(
          m, d, d.site_xpos[site], dirs[s].reshape(-1), group, 1, -1,
          geomid, dist[s], None, n, lidar_cfg.max_range,
      )
    dist = dist.reshape(-1)
    lidar = np.where(
        (dist < 0) | (dist > lidar_cfg.max_range), lidar_cfg.max_range, dist
    )
  else:
    lidar = np.zeros((0,))
  toe_force = -np.stack([
      d.sensordata[a:a + 3] for a in toe_contact_addresses(m)
  ])
  return Readings(
      pos=d.xpos[ids.trunk].copy(),
      rot=rot,
      lin_vel=d.qvel[0:3].copy(),
      ang_vel_body=d.qvel[3:6].copy(),
      joint_pos=d.qpos[ids.walk_qpos].copy(),
      joint_vel=d.qvel[ids.walk_dof].copy(),
      toe_force=toe_force,
      toe_pos=d.xpos[list(ids.toe_bodies)].copy(),
      seat_rot=d.xmat[ids.seat_body].reshape(3, 3).copy(),
      lidar=lidar,
      chair_pos=d.qpos[ids.chair_qpos].copy(),
  )


def pitch_roll(rot) -> tuple[jax.Array, jax.Array]:
  """Nose-up pitch and left-up roll (rad) of a frame, from its axes."""
  x_axis, y_axis = rot[:, 0], rot[:, 1]
  pitch = jp.arcsin(jp.clip(x_axis[2], -1.0, 1.0))
  roll = jp.arcsin(jp.clip(y_axis[2], -1.0, 1.0))
  return pitch, roll


def yaw_of(rot) -> jax.Array:
  return jp.arctan2(rot[1, 0], rot[0, 0])

