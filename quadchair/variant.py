"""The training variant of a scene model: only what walking needs.

Training pays for every degree of freedom and every candidate contact on
every physics step, so the physics backends may simulate a variant of the
scene (`env.physics_model = "training"`, issue 17), derived here at load
time from the same MJCF with `mujoco.MjSpec` (never a hand-kept copy):

- Welded joints: the joints walking holds still (the seat's back,
  footrest, armrests and, unless it reclines, tilt: chair joints that start
  an episode where the chair rule holds them and that it never moves) are
  deleted. Their bodies stay, fixed to their
  parents at that pose, so every body and geom keeps its id and body- and
  geom-indexed arrays keep their layout.
- Explicit contacts: every geom's contype and conaffinity are 0 and each
  geom walking touches the scene with (COLLIDERS) collides, through an
  explicit pair with the parameters MuJoCo would have combined, with the
  scene geoms the full model lets it touch. Trunk, chair and passenger
  touches are geometric (`touch.py`) and unchanged.
- Fewer MJX contact slots (MAX_CONTACTS). The solver stays the full
  model's (Newton, 4 iterations, 8 line-search iterations, joint limits
  on): it matches a converged solve, while 2 iterations change single
  steps' toe forces by 560 N at the 99th percentile and turning the limits
  off by 20 N; a looser tolerance changes no step
  (experiments/variant/README.md).

The full model stays what evaluation, the trip and rendering simulate.
`Layout` maps the variant's qpos, qvel and ctrl to the full model's by
name, so the env keeps writing and reading full-model vectors.
"""

import dataclasses

import mujoco
import numpy as np

from quadchair import chair
from quadchair import constants
from quadchair import scene
from quadchair import suspension

MODELS = ("full", "training")
# Not welded although walking sends them constant targets: the thigh-yaw
# (steering) joints flex under stance loads and the wheels roll on step
# edges; welding them and the seat's yaw moved the trunk 20 mm in ascent's
# first 0.5 s and raised descent's mean toe force by 12 %
# (experiments/variant/README.md).
# Joints always simulated: the chair rule moves the arm (and, in descent,
# the slider), the slider rests on its joint limit, whose compliance
# carries the passenger's fore-aft load, and the seat's yaw servo yields to
# the trunk's yaw: welding it moved ascent's trunk 11 mm in the first 0.5 s,
# against 0.1 mm with it simulated (experiments/variant/README.md).
KEEP = ("chair_arm", "chair_slider", "chair_yaw")
# rad or m: a chair joint starting this close to its held target is held
# (the home keyframe is written with 6 significant digits).
START_TOLERANCE = 1e-5
# The geoms that collide with the scene: the toes, and the wheels and the
# shanks, which open-loop walking drags over the floor and the treads in
# swing and on step edges (experiments/variant/README.md).
COLLIDERS = (constants.TOE_GEOMS + constants.WHEEL_GEOMS
             + constants.SHANK_GEOMS)
# MJX contact slots (the most penetrating kept; experiments/variant/README.md).
MAX_CONTACTS = 10
SENSOR_SETS = ("toe", "none")  # C MuJoCo reads the toe sensors; MJX none


def check(name: str) -> None:
  if name not in MODELS:
    raise ValueError(
        f"unknown env.physics_model {name!r}: use 'full' or 'training'"
    )


def held_joints(chair_cfg, descent: bool,
                start: dict[str, float]) -> dict[str, float]:
  """Joints walking holds still and the value (rad or m) it holds each at.

  A chair joint is held if the chair rule's target for it is constant
  (`chair.targets` is piecewise affine in the filtered and the measured
  trunk pitch, with its breaks inside the corners sampled here) and the
  episode `start`s it there: a seat that starts level and reclines is not
  still. KEEP joints are never held, nor the seat tilt where the seat
  suspension shares its body (`weld` fixes a body whole).
  """
  pitches = (-1.0, 0.0, chair_cfg.arm_max, 1.0)  # rad
  # No rates: the tilt's skyhook term, if on, is 0.
  at_rest_cfg = chair_cfg.copy_and_resolve_references()
  at_rest_cfg.tilt_skyhook = 0.0
  corners = np.stack([
      np.asarray(chair.targets(at_rest_cfg, f, p, descent,
                               chair.Feedback.at_rest(
                                   np.clip(f, 0.0, chair_cfg.arm_max))),
                 float)
      for f in pitches for p in pitches
  ])
  held = {}
  for name, a, column in zip(constants.CHAIR_JOINTS, corners[0], corners.T):
    if (name not in KEEP and np.all(column == a)
        and abs(start[name] - a) <= START_TOLERANCE):
      held[name] = float(a)
  if chair_cfg.suspension.enabled:
    held.pop(suspension.TILT_JOINT, None)
  return held


def start_pose(model: mujoco.MjModel) -> dict[str, float]:
  """{joint: qpos} of the scene's home keyframe, where episodes start."""
  return {model.joint(j).name: float(model.key_qpos[0, model.jnt_qposadr[j]])
          for j in range(model.njnt)}


@dataclasses.dataclass(frozen=True)
class Layout:
  """Where the variant's qpos, qvel and ctrl entries sit in the full model.

  The gathers and the arithmetic work on numpy and on jax arrays alike, with
  any leading batch axes.
  """

  qpos: np.ndarray  # (nq variant,) full-model qpos addresses
  ctrl: np.ndarray  # (nu variant,) full-model actuator ids
  qpos_src: np.ndarray  # (nq full,) variant qpos address (0 where welded)
  qpos_keep: np.ndarray  # (nq full,) 1 where simulated, 0 where welded
  qpos_held: np.ndarray  # (nq full,) welded values, 0 where simulated
  dof_src: np.ndarray  # (nv full,) variant dof address (0 where welded)
  dof_keep: np.ndarray  # (nv full,)

  @property
  def full_nq(self) -> int:
    return len(self.qpos_src)

  @property
  def full_nv(self) -> int:
    return len(self.dof_src)

  def to_variant_qpos(self, qpos_full):
    return qpos_full[..., self.qpos]

  def to_variant_ctrl(self, ctrl_full):
    return ctrl_full[..., self.ctrl]

  def to_full_qpos(self, qpos):
    """Full-model qpos, the welded joints at their held values."""
    return qpos[..., self.qpos_src] * self.qpos_keep + self.qpos_held

  def to_full_qvel(self, qvel):
    """Full-model qvel, the welded joints at rest."""
    return qvel[..., self.dof_src] * self.dof_keep


def _widths(model: mujoco.MjModel, joint: int) -> tuple[int, int]:
  """(qpos, dof) widths of a joint."""
  free, ball = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
  return {free: (7, 6), ball: (4, 3)}.get(int(model.jnt_type[joint]), (1, 1))


def layout(full: mujoco.MjModel, variant: mujoco.MjModel,
           held: dict[str, float]) -> Layout:
  """The Layout of `variant` in `full`, matched by joint and actuator name."""
  qpos = np.zeros(variant.nq, int)
  dof = np.zeros(variant.nv, int)
  for j in range(variant.njnt):
    nq, nv = _widths(variant, j)
    src = full.joint(variant.joint(j).name)
    va, vd = variant.jnt_qposadr[j], variant.jnt_dofadr[j]
    qpos[va:va + nq] = src.qposadr[0] + np.arange(nq)
    dof[vd:vd + nv] = src.dofadr[0] + np.arange(nv)
  qpos_held = np.zeros(full.nq)
  for name, value in held.items():
    qpos_held[full.joint(name).qposadr[0]] = value
  qpos_src, dof_src = np.zeros(full.nq, int), np.zeros(full.nv, int)
  qpos_src[qpos] = np.arange(variant.nq)
  dof_src[dof] = np.arange(variant.nv)
  qpos_keep, dof_keep = np.zeros(full.nq), np.zeros(full.nv)
  qpos_keep[qpos], dof_keep[dof] = 1.0, 1.0
  ctrl = np.array([full.actuator(variant.actuator(i).name).id
                   for i in range(variant.nu)], int)
  return Layout(qpos, ctrl, qpos_src, qpos_keep.astype(np.float32),
                qpos_held.astype(np.float32), dof_src,
                dof_keep.astype(np.float32))


def _relative_poses(full: mujoco.MjModel, held: dict[str, float]):
  """{joint: (pos, quat)} of each held joint's body in its parent's frame,
  with every held joint at its value."""
  d = mujoco.MjData(full)
  d.qpos[:] = full.qpos0
  for name, value in held.items():
    d.qpos[full.joint(name).qposadr[0]] = value
  mujoco.mj_kinematics(full, d)
  poses = {}
  for name in held:
    body = full.jnt_bodyid[full.joint(name).id]
    parent = full.body_parentid[body]
    rot = d.xmat[parent].reshape(3, 3)
    pos = rot.T @ (d.xpos[body] - d.xpos[parent])
    inv, quat = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(inv, d.xquat[parent])
    mujoco.mju_mulQuat(quat, inv, d.xquat[body])
    poses[name] = (pos, quat)
  return poses


def weld(spec: mujoco.MjSpec, full: mujoco.MjModel,
         held: dict[str, float]) -> None:
  """Deletes the held joints and their actuators and fixes each joint's
  body to its parent at the held pose."""
  poses = _relative_poses(full, held)
  for a in list(spec.actuators):
    if a.target in held:
      spec.delete(a)
  for name, (pos, quat) in poses.items():
    joint = spec.joint(name)
    body = joint.parent
    if len(body.joints) != 1:
      raise ValueError(f"cannot weld {name}: its body has other joints")
    body.pos, body.quat = pos, quat
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    spec.delete(joint)


def partners(full: mujoco.MjModel, geom: int) -> list[int]:
  """Scene geoms (on the world or a mocap body) that `geom` may collide
  with in the full model (contype/conaffinity)."""
  out = []
  for g in range(full.ngeom):
    body = full.geom_bodyid[g]
    if body != 0 and full.body_mocapid[body] < 0:
      continue
    if (full.geom_contype[geom] & full.geom_conaffinity[g]
        or full.geom_contype[g] & full.geom_conaffinity[geom]):
      out.append(g)
  return out


def pair_params(m: mujoco.MjModel, g1: int, g2: int) -> dict:
  """The contact parameters MuJoCo combines for a geom pair (mj_contactParam:
  the higher priority wins, else condim and friction are the larger and
  solref / solimp are mixed by solmix), as <pair> attributes."""
  p1, p2 = m.geom_priority[g1], m.geom_priority[g2]
  if p1 != p2:
    g = g1 if p1 > p2 else g2
    condim, fric = m.geom_condim[g], m.geom_friction[g]
    solref, solimp = m.geom_solref[g], m.geom_solimp[g]
  else:
    condim = max(m.geom_condim[g1], m.geom_condim[g2])
    fric = np.maximum(m.geom_friction[g1], m.geom_friction[g2])
    s1, s2 = m.geom_solmix[g1], m.geom_solmix[g2]
    tiny = mujoco.mjMINVAL
    if s1 >= tiny and s2 >= tiny:
      mix = s1 / (s1 + s2)
    else:
      mix = 0.5 if s1 < tiny and s2 < tiny else float(s1 >= tiny)
    r1, r2 = m.geom_solref[g1], m.geom_solref[g2]
    if r1[0] > 0 and r2[0] > 0:
      solref = mix * r1 + (1 - mix) * r2
    else:
      solref = np.minimum(r1, r2)
    solimp = mix * m.geom_solimp[g1] + (1 - mix) * m.geom_solimp[g2]
  return {
      "condim": int(condim),
      "friction": np.asarray(fric)[[0, 0, 1, 2, 2]],
      "solref": np.asarray(solref),
      "solimp": np.asarray(solimp),
      "margin": max(m.geom_margin[g1], m.geom_margin[g2]),
      "gap": max(m.geom_gap[g1], m.geom_gap[g2]),
  }


def contact_pairs(spec: mujoco.MjSpec, full: mujoco.MjModel) -> None:
  """Leaves only the COLLIDERS' contacts with their scene partners, as
  explicit pairs; no other geom takes part in the contact solver."""
  for g in spec.geoms:
    g.contype, g.conaffinity = 0, 0
  for name in COLLIDERS:
    geom = full.geom(name).id
    for g in partners(full, geom):
      other = full.geom(g).name
      if not other:
        raise ValueError(f"scene geom {g} needs a name to pair it with {name}")
      pair = spec.add_pair(geomname1=name, geomname2=other)
      for key, value in pair_params(full, geom, g).items():
        setattr(pair, key, value)


def keep_sensors(spec: mujoco.MjSpec, sensors: str) -> None:
  """Keeps the toe contact sensors ("toe") or none ("none")."""
  if sensors not in SENSOR_SETS:
    raise ValueError(
        f"unknown variant sensor set {sensors!r}: use {SENSOR_SETS}")
  for s in list(spec.sensors):
    if sensors == "none" or s.type != mujoco.mjtSensor.mjSENS_CONTACT:
      spec.delete(s)


def contact_slots(spec: mujoco.MjSpec) -> None:
  """MJX keeps the MAX_CONTACTS most penetrating contacts per step."""
  name = "max_contact_points"
  slots = [n for n in spec.numerics if n.name == name]
  (slots[0] if slots else spec.add_numeric(name=name)).data = [MAX_CONTACTS]


def derive(spec: mujoco.MjSpec, full: mujoco.MjModel,
           held: dict[str, float], sensors: str):
  """(variant MjModel, Layout) of a scene spec (edited in place) that
  compiles to `full`."""
  for key in spec.keys:  # rewritten below for the variant's layout
    key.qpos, key.ctrl = [], []
  weld(spec, full, held)
  contact_pairs(spec, full)
  keep_sensors(spec, sensors)
  contact_slots(spec)
  model = spec.compile()
  lay = layout(full, model, held)
  model.key_qpos[:] = full.key_qpos[:, lay.qpos]
  model.key_ctrl[:] = full.key_ctrl[:, lay.ctrl]
  return model, lay


def load(stair, task, chair_cfg, sensors: str = "toe",
         robot_xml=constants.ROBOT_XML, slide: bool = False):
  """(variant MjModel, Layout) of a staircase scene for a task and chair
  config (the held chair pose differs between them); `slide` as in
  `scene.load`."""
  spec, _ = scene.load_spec(stair, task, robot_xml,
                            suspension=chair_cfg.suspension, slide=slide)
  try:
    full = spec.compile()
    held = held_joints(chair_cfg, task == "descent", start_pose(full))
    return derive(spec, full, held, sensors)
  except ValueError as e:
    reason = str(e).strip().splitlines()[0] if str(e).strip() else "unknown"
    raise scene.ModelError(
        f"training variant does not load: {reason}") from None
