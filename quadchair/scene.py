"""Loads the robot in a staircase scene and resolves MJCF names to ids once.

Both the MJX environment and the CPU MuJoCo evaluator load their model here,
from models/quadchair/quadchair.xml plus a generated staircase, so they
simulate the same plant. The per-environment quantities (riser height, goal,
passenger mass) are applied with the functions below, by both backends.
"""

import dataclasses
import pathlib

import mujoco
import numpy as np

from quadchair import constants
from quadchair import stair_shapes
from quadchair import stairs
from quadchair import suspension as suspension_lib


class ModelError(ValueError):
  """A model file that does not load; the message says which and why."""


def _robot_assets(robot_xml: pathlib.Path) -> dict[str, bytes]:
  try:
    return {robot_xml.name: robot_xml.read_bytes()}
  except OSError as e:
    raise ModelError(f"cannot read robot model {robot_xml}: {e.strerror}") from None


def compile_xml(xml: str, assets: dict[str, bytes], what: str) -> mujoco.MjModel:
  """Compiles MJCF text; a failure names the file and MuJoCo's reason."""
  try:
    return mujoco.MjModel.from_xml_string(xml, assets)
  except ValueError as e:
    reason = str(e).strip().splitlines()[0] if str(e).strip() else "unknown"
    raise ModelError(f"{what} does not load in MuJoCo: {reason}") from None


def load_model_file(path) -> mujoco.MjModel:
  """Loads an MJCF file from disk with a one-line error on failure."""
  path = pathlib.Path(path)
  if not path.is_file():
    raise ModelError(f"model file {path} does not exist")
  try:
    return mujoco.MjModel.from_xml_path(str(path))
  except ValueError as e:
    reason = str(e).strip().splitlines()[0] if str(e).strip() else "unknown"
    raise ModelError(f"{path} does not load in MuJoCo: {reason}") from None


def spec_from(stair) -> stairs.StairSpec:
  """A StairSpec from a scene name, a spec, or a dict of spec fields."""
  if isinstance(stair, stairs.StairSpec):
    return stair
  if isinstance(stair, str):
    return stairs.scene_spec(stair)
  fields = dict(stair)
  known = {f.name for f in dataclasses.fields(stairs.StairSpec)}
  unknown = sorted(set(fields) - known)
  if unknown:
    raise stairs.StairError(
        f"unknown staircase field(s) {', '.join(unknown)}: known fields are"
        f" {', '.join(sorted(known))}"
    )
  return stairs.StairSpec(**fields)


# Sensor sets a scene can be compiled with: the MJCF's own; the MJCF's plus
# one net-contact-force sensor per toe (what C MuJoCo reads the toe forces
# from); the toe sensors alone (the C MuJoCo training backend, which needs
# nothing else and saves the other sensors' cost on every step).
SENSOR_SETS = ("mjcf", "mjcf+toe", "toe")


def toe_contact_sensors() -> str:
  """MJCF of the toe force sensors: MuJoCo's net contact force on each toe
  geom (world frame; the sensor reports the force the toe exerts, so the
  force on the toe is its negative)."""
  rows = "".join(
      f'<contact name="{g}_contact" geom1="{g}" data="force"'
      ' reduce="netforce"/>'
      for g in constants.TOE_GEOMS
  )
  return f"<sensor>{rows}</sensor>"


def load(
    stair="stairs",
    task: stairs.Task = "ascent",
    robot_xml: pathlib.Path = constants.ROBOT_XML,
    sensors: str = "mjcf",
    suspension=None,
    slide: bool = False,
    slots: stair_shapes.Slots | None = None,
):
  """Returns (MjModel, StairScene) for a staircase and task.

  `sensors` picks one of SENSOR_SETS (MJX accepts only "mjcf": it has no
  net-force contact sensor). `suspension`, a chair.suspension config, adds
  the seat suspension where it is enabled (`quadchair.suspension`).
  `slide` makes the walls mocap bodies too (`stairs.to_mjcf`); `slots`
  parks unused boxes into the model so it holds that many
  (`stair_shapes.park`; the scene returned holds them too).
  """
  if task not in ("ascent", "descent"):
    raise ValueError(f"unknown task {task!r}: use 'ascent' or 'descent'")
  if sensors not in SENSOR_SETS:
    raise ValueError(f"unknown sensor set {sensors!r}: use {SENSOR_SETS}")
  spec = spec_from(stair)
  built = stairs.build(spec)
  if slots is not None:
    built = stair_shapes.park(built, slots)
  name = stair if isinstance(stair, str) else spec.kind
  xml = stairs.to_mjcf(built, name, task, robot_file=robot_xml.name,
                       slide=slide)
  sprung = suspension is not None and suspension.enabled
  if sensors == "mjcf" and not sprung:
    model = compile_xml(xml, _robot_assets(robot_xml), f"scene {name!r}")
    return model, built
  if sensors != "mjcf":
    head, tail = xml.rsplit("</mujoco>", 1)
    xml = head + toe_contact_sensors() + "</mujoco>" + tail
  try:
    mj_spec = mujoco.MjSpec.from_string(xml, _robot_assets(robot_xml))
    if sensors == "toe":
      for s in list(mj_spec.sensors):
        if s.type != mujoco.mjtSensor.mjSENS_CONTACT:
          mj_spec.delete(s)
    if sprung:
      suspension_lib.add_to_spec(mj_spec, suspension)
    model = mj_spec.compile()
  except ValueError as e:
    reason = str(e).strip().splitlines()[0] if str(e).strip() else "unknown"
    raise ModelError(f"scene {name!r} does not load in MuJoCo: {reason}") from None
  return model, built


def load_spec(
    stair="stairs",
    task: stairs.Task = "ascent",
    robot_xml: pathlib.Path = constants.ROBOT_XML,
    suspension=None,
    slide: bool = False,
    slots: stair_shapes.Slots | None = None,
):
  """Returns (MjSpec, StairScene): the editable scene of `load` with the
  sensors "mjcf+toe" (and the seat `suspension` where it is enabled), from
  which `quadchair.variant` derives its model."""
  if task not in ("ascent", "descent"):
    raise ValueError(f"unknown task {task!r}: use 'ascent' or 'descent'")
  spec = spec_from(stair)
  built = stairs.build(spec)
  if slots is not None:
    built = stair_shapes.park(built, slots)
  name = stair if isinstance(stair, str) else spec.kind
  xml = stairs.to_mjcf(built, name, task, robot_file=robot_xml.name,
                       slide=slide)
  head, tail = xml.rsplit("</mujoco>", 1)
  xml = head + toe_contact_sensors() + "</mujoco>" + tail
  try:
    mj_spec = mujoco.MjSpec.from_string(xml, _robot_assets(robot_xml))
    if suspension is not None and suspension.enabled:
      suspension_lib.add_to_spec(mj_spec, suspension)
    return mj_spec, built
  except ValueError as e:
    reason = str(e).strip().splitlines()[0] if str(e).strip() else "unknown"
    raise ModelError(
        f"scene {name!r} does not load in MuJoCo: {reason}") from None


@dataclasses.dataclass(frozen=True)
class Ids:
  """Ids and addresses of the named MJCF elements, resolved once."""

  trunk: int
  passenger: int
  seat_body: int
  seat_site: int
  imu_site: int
  lidar_sites: tuple[int, ...]
  toe_geoms: tuple[int, ...]
  toe_bodies: tuple[int, ...]
  wheel_geoms: tuple[int, ...]
  walk_qpos: np.ndarray  # (12,) qpos addresses, WALK_JOINTS order
  walk_dof: np.ndarray  # (12,) dof addresses
  leg_act: np.ndarray  # (4, 4) actuator ids [hip, upper1, upper2, lower]
  wheel_act: np.ndarray  # (4,)
  chair_act: np.ndarray  # (8,)
  chair_qpos: np.ndarray  # (8,)
  suspension_act: int  # the seat suspension's levelling force; -1: none
  # the actuators of its horizontal slides (suspension.HORIZONTAL present,
  # in that order): (0,), (1,) or (2,)
  horizontal_act: np.ndarray
  box_mocap: np.ndarray  # (nbox,) mocap ids of StairScene.solid_boxes
  # (nwall,) mocap ids of StairScene.wall_boxes where the walls slide
  # (`load(slide=True)`); empty where they are static geoms.
  wall_mocap: np.ndarray
  goal_mocap: int
  body_geoms: np.ndarray  # geoms whose touching the stairs is a failure
  # The staircase's geoms: its solid boxes' and its walls', in
  # StairScene.solid_boxes and wall_boxes order.
  box_geoms: np.ndarray
  wall_geoms: np.ndarray

  @classmethod
  def resolve(cls, model: mujoco.MjModel, built: stairs.StairScene) -> "Ids":
    def body(n):
      return model.body(n).id

    def geom(n):
      return model.geom(n).id

    def site(n):
      return model.site(n).id

    def jnt(n):
      return model.joint(n)

    def act(n):
      return model.actuator(n).id

    passenger = body(constants.PASSENGER_BODY)
    chair_bodies = {
        body(n)
        for n in ("chair_seat", "chair_footrest", "chair_back", "trunk")
    }
    body_geoms = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] in chair_bodies | {passenger}
    ]
    return cls(
        trunk=body(constants.ROOT_BODY),
        passenger=passenger,
        seat_body=body(constants.SEAT_BODY),
        seat_site=site(constants.SEAT_SITE),
        imu_site=site(constants.IMU_SITE),
        lidar_sites=tuple(site(n) for n in constants.LIDAR_SITES),
        toe_geoms=tuple(geom(n) for n in constants.TOE_GEOMS),
        toe_bodies=tuple(body(n) for n in constants.TOE_GEOMS),
        wheel_geoms=tuple(geom(n) for n in constants.WHEEL_GEOMS),
        walk_qpos=np.array(
            [jnt(n).qposadr[0] for n in constants.WALK_JOINTS]
        ),
        walk_dof=np.array([jnt(n).dofadr[0] for n in constants.WALK_JOINTS]),
        leg_act=np.array([
            [act(f"{leg}_{j}") for j in ("hip", "upper1", "upper2", "lower")]
            for leg in constants.LEGS
        ]),
        wheel_act=np.array([act(n) for n in constants.WHEEL_JOINTS]),
        chair_act=np.array([act(n) for n in constants.CHAIR_JOINTS]),
        chair_qpos=np.array(
            [jnt(n).qposadr[0] for n in constants.CHAIR_JOINTS]
        ),
        suspension_act=mujoco.mj_name2id(
            model, mujoco.mjtObj.mjOBJ_ACTUATOR, suspension_lib.JOINT),
        horizontal_act=np.array([
            a for a in (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                          n)
                        for n in suspension_lib.HORIZONTAL) if a >= 0
        ], int),
        box_mocap=np.array([
            model.body_mocapid[body(b.name)] for b in built.solid_boxes
        ]),
        wall_mocap=np.array([
            model.body_mocapid[i] for i in (
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b.name)
                for b in built.wall_boxes) if i >= 0
        ], int),
        goal_mocap=int(model.body_mocapid[body(constants.GOAL_BODY)]),
        body_geoms=np.array(body_geoms),
        box_geoms=np.array([geom(b.name) for b in built.solid_boxes], int),
        wall_geoms=np.array([geom(b.name) for b in built.wall_boxes], int),
    )


def passenger_inertia(model: mujoco.MjModel, ids: Ids, mass):
  """(body_mass, body_inertia) with the passenger scaled to `mass` kg.

  The passenger keeps its shape and centre of mass; its density scales, so
  mass and inertia scale together. Works on numpy and on jax arrays (the
  MJX env calls it per environment inside its step).
  """
  import jax.numpy as jp  # pylint: disable=import-outside-toplevel

  mass_model = float(model.body_mass[ids.passenger])
  body_mass = jp.asarray(model.body_mass).at[ids.passenger].set(mass)
  inertia = jp.asarray(model.body_inertia)
  inertia = inertia.at[ids.passenger].set(
      inertia[ids.passenger] * (mass / mass_model)
  )
  return body_mass, inertia


def set_passenger_mass(model: mujoco.MjModel, ids: Ids, mass: float):
  """Sets the passenger mass of a CPU MjModel in place (kg)."""
  scale = mass / float(model.body_mass[ids.passenger])
  model.body_mass[ids.passenger] = mass
  model.body_inertia[ids.passenger] *= scale


def box_tops(levels, top_offsets, riser):
  """Top heights (m) of boxes of the given levels; numpy or jax riser.

  Tops lower than stairs.MIN_STEP are sunk below the floor (see there).
  """
  import jax.numpy as jp  # pylint: disable=import-outside-toplevel

  top = jp.asarray(levels) * riser + jp.asarray(top_offsets)
  return jp.where(top < stairs.MIN_STEP, stairs.SUNK_TOP, top)


def box_centers(built: stairs.StairScene, riser, tread=None, width=None):
  """(nbox, 3) box centres for a riser height (m); numpy or jax riser.

  `tread` and `width` (m), where given, slide the boxes to that flight's
  (`stairs.Box.tread_shift`; a staircase mix, quadchair.stair_mix)."""
  import jax.numpy as jp  # pylint: disable=import-outside-toplevel

  boxes = built.solid_boxes
  level = np.array([b.level for b in boxes], float)
  offset = np.array([b.top_offset for b in boxes], float)
  half = np.array([b.half_size[2] for b in boxes], float)
  z = box_tops(level, offset, riser) - half
  xy = _slid_xy(built, boxes, tread, width)
  return jp.concatenate([xy, z[:, None]], axis=1)


def wall_centers(built: stairs.StairScene, tread=None, width=None):
  """(nwall, 3) wall centres (m) at the spec's riser, slid like
  `box_centers` where `tread` and `width` are given."""
  import jax.numpy as jp  # pylint: disable=import-outside-toplevel

  boxes = built.wall_boxes
  z = np.array([b.center(built.spec.riser)[2] for b in boxes], float)
  xy = _slid_xy(built, boxes, tread, width)
  return jp.concatenate([xy, jp.asarray(z).reshape(-1, 1)], axis=1)


def _slid_xy(built, boxes, tread, width):
  """(n, 2) plan centres of `boxes`, slid to `tread` and `width` (m)."""
  import jax.numpy as jp  # pylint: disable=import-outside-toplevel

  xy = jp.asarray(np.array([b.center_xy for b in boxes]).reshape(-1, 2))
  if tread is not None:
    shift = np.array([b.tread_shift for b in boxes], float)
    xy = xy.at[:, 0].add(shift * (tread - built.spec.tread))
  if width is not None:
    shift = np.array([b.width_shift for b in boxes], float)
    xy = xy.at[:, 1].add(shift * (width - built.spec.width))
  return xy
