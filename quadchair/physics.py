"""Physics backends of the stair env: MJX, or C MuJoCo called from JAX.

`StairEnv` composes its step from pure JAX (TG, IK, observation, reward,
curriculum) and a physics backend with one interface:

  reset(qpos, ctrl, mocap_pos, mass, active, *, mocap_quat, geom_size)
      -> data                                   (kinematics computed)
  step(data, ctrl, mass, nstep, sense, *, geom_size) -> data
                                                (nstep physics steps)
  readings(data, lidar, *, geom_size) -> sensors.Readings
                                                (lidar=False: rays may wait)
  lidar(data, *, geom_size) -> (R,) LiDAR distances

`data` is whatever the backend carries in the env State; the env reads only
`qpos`, `qvel`, `xpos`, `xmat`, `geom_xpos` and `geom_xmat` from it.

Shaped boxes, a different staircase in each env of one model:
`make(..., shaped_geoms)` names box geoms whose half sizes may differ per env.
`geom_size` ((len(shaped_geoms), 3) m) gives them, and `mocap_quat`
((nmocap, 4), at reset) the mocap bodies' orientations; None is the model's.
Sizes are fixed over an episode: the caller passes the same ones to every
call, as it does the mass. MJX swaps them into its model (with the bounds its
cull reads); C MuJoCo gives each sim its own `geom_size`, `geom_rbound`,
`geom_aabb` and body bounding volume (`Batch.expand`), as MuJoCo's compiler
writes them for a box, and carries `mocap_quat` in its state. Without shaped
geoms both run exactly as without this feature, and `mocap_quat` is refused.

Either backend may simulate the training variant of the scene
(`quadchair.variant`) given its `Layout`: it maps the env's full-model ctrl
and qpos to the variant's before a call and the variant's qpos and qvel back
to full-model vectors after one (welded joints at their held values, at
rest), so the env's ids and shapes stay the full model's.

`MjxPhysics` is MJX (`mjx.step`): the GPU path, vmapped and jitted with the
rest of the env. On the training variant its step runs the narrow phase on
each collider's nearest boxes only (`quadchair.broadphase`, exact).

`MujocoPhysics` steps C MuJoCo: `mujoco.batch.Batch` runs every env of a
vmapped call on a C thread pool, bit-identical to one `MjData` per env at any
thread count, and `jax.pure_callback` calls it from inside the jitted,
vmapped, scanned training step. The env's state stays a pure pytree: the
float64 physics state rides in it as uint32 bits (exactly; no float32
rounding between steps), next to float32 copies of the fields the JAX code
reads. Nothing that MuJoCo does is redone here: stepping, kinematics, the
toe contact forces (MuJoCo `contact` sensors, net force per toe) and the
LiDAR rays (`Batch.ray`) all run in C. What the env sees equals what
`cpu_sim.CpuSim` (the evaluator's simulator) sees after `mj_step`: derived
fields one substep behind the state, as MuJoCo defines them.

Divergence: MuJoCo's automatic reset on a bad state is disabled
(mjDSBL_AUTORESET), so a blow-up stays a NaN in that env alone and the env
ends its episode as "diverged" instead of silently restarting the physics.
"""

import copy
import functools
import os
import threading
from typing import NamedTuple

import jax
import jax.numpy as jp
import mujoco
from mujoco import batch as mj_batch
from mujoco import mjx
import numpy as np

from quadchair import broadphase
from quadchair import constants
from quadchair import scene
from quadchair import sensors
from quadchair import variant

BACKENDS = ("mjx", "mujoco")
CHOICES = BACKENDS + ("auto",)  # auto: MJX on an accelerator, else C MuJoCo
# MjData fields carried between C MuJoCo calls: everything mj_step reads
# that changes over an episode (ctrl is written before every step).
STATE_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart", "mocap_pos")
# ... and, where boxes are shaped, their orientations (set at reset).
SHAPED_STATE_FIELDS = STATE_FIELDS + ("mocap_quat",)
# Derived MjData fields the env reads after each call.
OUTPUT_FIELDS = ("xpos", "xmat", "geom_xpos", "geom_xmat", "site_xpos",
                 "sensordata")


class PhysicsError(ValueError):
  """A backend that cannot run as configured; the message says why."""


def check_backend(name: str, nthread: int) -> None:
  if name not in CHOICES:
    raise PhysicsError(
        f"unknown physics backend env.backend={name!r}: use one of"
        f" {', '.join(CHOICES)}"
    )
  if nthread < 0:
    raise PhysicsError(
        f"env.mujoco_threads={nthread}: use 0 (all cores) or a positive count"
    )


def resolve(name: str, platform: str | None = None) -> str:
  """"auto" -> "mjx" on an accelerator platform (default: JAX's), else
  "mujoco"."""
  if name != "auto":
    return name
  platform = platform or jax.default_backend()
  return "mjx" if platform != "cpu" else "mujoco"


def available_cores() -> int:
  """CPU cores this process may run on (cgroup/affinity aware)."""
  try:
    return len(os.sched_getaffinity(0))
  except AttributeError:  # not Linux
    return os.cpu_count() or 1


def physical_memory() -> int:
  """Bytes of RAM on this machine."""
  return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def disable_autoreset(model: mujoco.MjModel) -> None:
  """Keeps a diverged state (NaN) instead of MuJoCo's silent reset."""
  model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)


def make(name: str, model: mujoco.MjModel, ids: scene.Ids, lidar_cfg,
         impl: str = "jax", nthread: int = 0,
         layout: variant.Layout | None = None, shaped_geoms=()):
  """The physics backend `name` (see CHOICES) for a scene model; `layout`
  when `model` is the training variant of the model `ids` resolve on;
  `shaped_geoms`: box geom ids whose half sizes may differ per env."""
  check_backend(name, nthread)
  if resolve(name) == "mjx":
    return MjxPhysics(model, ids, lidar_cfg, impl, layout, shaped_geoms)
  return MujocoPhysics(model, ids, lidar_cfg, nthread, layout, shaped_geoms)


# ---------------------------------------------------------------------------
# Shaped boxes
# ---------------------------------------------------------------------------


def shaped_ids(model: mujoco.MjModel, shaped_geoms,
               layout: variant.Layout | None) -> np.ndarray:
  """`shaped_geoms` as an int array, checked: boxes, each its body's only
  collider at the body's inertial frame (so the body's bounding volume is
  the box's own), on the full model; a one-line PhysicsError otherwise."""
  geoms = np.asarray(shaped_geoms, int).reshape(-1)
  if geoms.size and layout is not None:
    raise PhysicsError(
        "shaped_geoms need env.physics_model=full: the training variant's"
        " contacts are planned on one layout of the boxes"
    )
  if len(set(geoms.tolist())) < geoms.size:
    raise PhysicsError(f"shaped_geoms {geoms.tolist()} repeat a geom")
  for g in geoms:
    _check_shaped(model, int(g))
  return geoms


def _check_shaped(model: mujoco.MjModel, g: int) -> None:
  """A one-line PhysicsError where geom `g` cannot be a shaped box."""
  if not 0 <= g < model.ngeom:
    raise PhysicsError(f"shaped geom {g}: the model has {model.ngeom} geoms")
  name = model.geom(g).name or f"#{g}"
  kind = mujoco.mjtGeom(model.geom_type[g]).name.removeprefix("mjGEOM_")
  if kind != "BOX":
    raise PhysicsError(
        f"shaped geom {name!r} is a {kind.lower()}: only boxes may change"
        " size per env"
    )
  b = model.geom_bodyid[g]
  nbvh, adr = model.body_bvhnum[b], model.body_bvhadr[b]
  alone = nbvh == 0 or (nbvh == 1 and model.bvh_nodeid[adr] == g)
  framed = (np.array_equal(model.geom_pos[g], model.body_ipos[b])
            and np.array_equal(model.geom_quat[g], model.body_iquat[b]))
  if not (alone and framed):
    raise PhysicsError(
        f"shaped geom {name!r} must be its body's only collider, at the"
        " body's inertial frame (its bounding volume is then the box's own)"
    )


def check_shape_args(shaped: np.ndarray, mocap_quat=None,
                     geom_size=None) -> None:
  """A one-line PhysicsError for per-env shapes a backend cannot take."""
  if mocap_quat is not None and not shaped.size:
    raise PhysicsError(
        "mocap_quat needs shaped_geoms (physics.make): without them the boxes"
        " keep the model's orientation"
    )
  if geom_size is not None and jp.shape(geom_size)[-2:] != (shaped.size, 3):
    raise PhysicsError(
        f"geom_size has shape {jp.shape(geom_size)}: give (..., {shaped.size},"
        " 3) half sizes, one row per shaped geom"
    )


def _box_rbound(half: np.ndarray) -> np.ndarray:
  """Bounding sphere radius (m) of boxes with half sizes `half` (..., 3), as
  MuJoCo's compiler computes it (float64, in this order)."""
  x, y, z = half[..., 0], half[..., 1], half[..., 2]
  return np.sqrt(x * x + y * y + z * z)


def _exact(value, model_value: np.ndarray) -> np.ndarray:
  """float32 `value` as float64; where it is `model_value` rounded to
  float32, `model_value` itself: an untouched box stays the model's."""
  value = np.asarray(value)
  same = value == np.float32(model_value)
  return np.where(same, model_value, value.astype(np.float64))


# ---------------------------------------------------------------------------
# MJX
# ---------------------------------------------------------------------------


class Mapped(NamedTuple):
  """MJX Data of the training variant with full-model qpos and qvel."""

  data: mjx.Data
  qpos: jax.Array  # (nq,) full model
  qvel: jax.Array  # (nv,) full model

  @property
  def xpos(self):
    return self.data.xpos

  @property
  def xmat(self):
    return self.data.xmat

  @property
  def geom_xpos(self):
    return self.data.geom_xpos

  @property
  def geom_xmat(self):
    return self.data.geom_xmat


class MjxPhysics:
  """MJX: the whole step is JAX, vmapped and jitted with the env; its data is
  mjx.Data, or `Mapped` for the training variant."""

  name = "mjx"

  def __init__(self, model: mujoco.MjModel, ids: scene.Ids, lidar_cfg,
               impl: str = "jax", layout: variant.Layout | None = None,
               shaped_geoms=()):
    self._shaped = shaped_ids(model, shaped_geoms, layout)
    # MJX computes no MuJoCo sensors: readings come from `sensors.from_mjx`.
    m = copy.deepcopy(model)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    self.mj_model = model
    self.model = mjx.put_model(m, impl=impl)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    self._data0 = mjx.put_data(m, d, impl=impl)
    self._ids = ids
    self._lidar = lidar_cfg
    self._layout = layout
    # The variant's contacts: each collider against its nearest boxes only
    # (exact, quadchair.broadphase); the full model stays mjx.step's.
    self._culls = (broadphase.plan(m) if layout is not None and impl == "jax"
                   else {})

  def _mjx_step(self, model, d):
    if self._culls:
      return broadphase.step(model, d, self._culls)
    return mjx.step(model, d)

  def _mapped(self, d: mjx.Data):
    """`d` as the env reads it: full-model qpos and qvel."""
    lay = self._layout
    if lay is None:
      return d
    return Mapped(d, lay.to_full_qpos(d.qpos), lay.to_full_qvel(d.qvel))

  def _ctrl(self, ctrl):
    return ctrl if self._layout is None else self._layout.to_variant_ctrl(ctrl)

  def model_for(self, mass, geom_size=None):
    """The MJX model with the passenger's mass (kg) and inertia scaled and
    the shaped boxes' half sizes `geom_size` (m; None: the model's)."""
    body_mass, body_inertia = scene.passenger_inertia(
        self.mj_model, self._ids, mass
    )
    model = self.model.tree_replace(
        {"body_mass": body_mass, "body_inertia": body_inertia}
    )
    return self._sized(model, geom_size)

  def _sized(self, model: mjx.Model, geom_size) -> mjx.Model:
    """`model` with the shaped boxes' half sizes (m) and bounds: the radius
    MJX's optional pair cull reads and the local AABB."""
    check_shape_args(self._shaped, geom_size=geom_size)
    if geom_size is None:
      return model
    g = self._shaped
    half = jp.asarray(geom_size, model.geom_size.dtype)
    return model.tree_replace({
        "geom_size": model.geom_size.at[g].set(half),
        "geom_rbound": model.geom_rbound.at[g].set(
            jp.linalg.norm(half, axis=-1)),
        "geom_aabb": model.geom_aabb.at[g, 3:].set(half),
    })

  def reset(self, qpos, ctrl, mocap_pos, mass, active=None, *,
            mocap_quat=None, geom_size=None):
    del mass, active  # kinematics depend on neither
    check_shape_args(self._shaped, mocap_quat)
    if self._layout is not None:
      qpos = self._layout.to_variant_qpos(qpos)
    d0 = self._data0
    data = d0.replace(
        qpos=qpos,
        qvel=jp.zeros_like(d0.qvel),
        qacc_warmstart=jp.zeros_like(d0.qacc_warmstart),
        ctrl=self._ctrl(ctrl),
        mocap_pos=mocap_pos,
        time=jp.zeros(()),
    )
    if mocap_quat is not None:
      data = data.replace(mocap_quat=mocap_quat)
    model = self._sized(self.model, geom_size)
    return self._mapped(mjx.kinematics(model, data))

  def step(self, data, ctrl, mass, nstep: int, sense=None, *,
           geom_size=None):
    del sense  # readings are computed from the final data when asked
    model = self.model_for(mass, geom_size)
    d = data if self._layout is None else data.data
    d = d.replace(ctrl=self._ctrl(ctrl))

    def substep(d, _):
      return self._mjx_step(model, d), None

    return self._mapped(jax.lax.scan(substep, d, None, length=nstep)[0])

  def readings(self, data, lidar: bool = True, *,
               geom_size=None) -> sensors.Readings:
    """Readings of `data`; `lidar=False` leaves the rays to `lidar`."""
    if self._layout is not None:  # from_mjx indexes full-model qpos / qvel
      data = data.data.replace(qpos=data.qpos, qvel=data.qvel)
    model = self._sized(self.model, geom_size)
    return sensors.from_mjx(model, data, self._ids, self._lidar, lidar)

  def lidar(self, data, *, geom_size=None) -> jax.Array:
    """(R,) LiDAR distances (m) of `data`, cast on the shaped boxes."""
    d = data if self._layout is None else data.data
    model = self._sized(self.model, geom_size)
    return sensors.lidar_mjx(model, d, self._ids, self._lidar)


# ---------------------------------------------------------------------------
# C MuJoCo
# ---------------------------------------------------------------------------


class CData(NamedTuple):
  """One env's C MuJoCo state as it rides in the JAX env State."""

  # uint32 (2 * nstate,): float64 bits of STATE_FIELDS (SHAPED_STATE_FIELDS
  # where boxes are shaped)
  state: jax.Array
  qpos: jax.Array  # (nq,) float32 of the full model, as the JAX code reads
  qvel: jax.Array  # (nv,)
  xpos: jax.Array  # (nbody, 3), one substep behind the state (mj_step)
  xmat: jax.Array  # (nbody, 3, 3)
  geom_xpos: jax.Array  # (ngeom, 3)
  geom_xmat: jax.Array  # (ngeom, 3, 3)
  toe_force: jax.Array  # (4, 3) N, net contact force on each toe, world
  lidar: jax.Array  # (R,) m, misses at max range; from the last sensing step


def cpu_model(model: mujoco.MjModel) -> mujoco.MjModel:
  """A copy of a scene model for C MuJoCo training: no divergence reset."""
  m = copy.deepcopy(model)
  disable_autoreset(m)
  return m


class _Host:
  """The numpy side: one `mujoco.batch.Batch` per batch size, serialised."""

  def __init__(self, model: mujoco.MjModel, ids: scene.Ids, lidar_cfg,
               nthread: int, layout: variant.Layout | None,
               shaped: np.ndarray):
    self.model = model
    self.layout = layout
    self.shaped = shaped
    self.fields = SHAPED_STATE_FIELDS if shaped.size else STATE_FIELDS
    self.nq = model.nq if layout is None else layout.full_nq
    self.nv = model.nv if layout is None else layout.full_nv
    self.ids = ids
    self.lidar_cfg = lidar_cfg
    self.nthread = nthread or available_cores()
    self._batches = {}
    self._lock = threading.Lock()
    d = mujoco.MjData(model)
    self.sizes = {f: np.asarray(getattr(d, f)).size for f in self.fields}
    self.nstate = sum(self.sizes.values())
    self._mass0 = float(model.body_mass[ids.passenger])
    self._inertia0 = model.body_inertia[ids.passenger].copy()
    self.size0 = model.geom_size[shaped].copy()  # m, half sizes
    self.quat0 = model.key_mquat[0].reshape(-1, 4).copy()  # the reset's
    # the shaped boxes' body bounding volumes (each a leaf), where they
    # collide (a box that collides with nothing has none)
    leaves = model.body_bvhadr[model.geom_bodyid[shaped]]
    self._has_leaf = leaves >= 0
    self._leaves = leaves[self._has_leaf]
    self._toe_adr = sensors.toe_contact_addresses(model)
    self._lidar_local = (
        sensors.lidar_directions(lidar_cfg) if lidar_cfg.enabled else None
    )
    self._group = np.array(
        [int(g == constants.SCENE_GEOM_GROUP) for g in range(6)], np.uint8
    )

  def _batch(self, n: int) -> mj_batch.Batch:
    b = self._batches.get(n)
    if b is None:
      b = mj_batch.Batch(self.model, nsim=n, nthread=self.nthread)
      for f in OUTPUT_FIELDS:  # derived fields are copied out once bound
        b.bind(f)
      b.reset(keyframe=np.zeros(n, np.int32))
      b.expand("body_mass")
      b.expand("body_inertia")
      for f in self._size_fields():
        b.expand(f)
      self._batches[n] = b
    return b

  def _size_fields(self) -> tuple[str, ...]:
    """The model fields each sim has its own of for shaped boxes."""
    if not self.shaped.size:
      return ()
    bounds = ("bvh_aabb",) if self._leaves.size else ()
    return ("geom_size", "geom_rbound", "geom_aabb") + bounds

  # -- state rows <-> packed float64 bits ----------------------------------

  def _write_state(self, b, ids, packed: np.ndarray):
    off = 0
    for f in self.fields:
      size = self.sizes[f]
      if size:
        view = b.bind(f)
        rows = packed[:, off:off + size].reshape((-1,) + view.shape[1:])
        if ids is None:
          view[...] = rows
        else:
          view[ids] = rows
      off += size

  def _read_state(self, b, ids) -> np.ndarray:
    parts = []
    for f in self.fields:
      if self.sizes[f]:
        view = b.bind(f)
        rows = view if ids is None else view[ids]
        parts.append(np.asarray(rows, np.float64).reshape(len(rows), -1))
    return np.concatenate(parts, axis=1)

  def _set_masses(self, b, ids, mass: np.ndarray):
    """Passenger mass and inertia per sim, exactly as CpuSim sets them."""
    p = self.ids.passenger
    masses, inertias = b.expand("body_mass"), b.expand("body_inertia")
    rows = np.arange(b.nsim) if ids is None else ids
    m = mass.astype(np.float64)
    changed = masses[rows, p] != m
    if np.any(changed):
      r = rows[changed]
      masses[r, p] = m[changed]
      inertias[r, p] = self._inertia0[None] * (m[changed] / self._mass0)[:, None]

  def _set_sizes(self, b, ids, size: np.ndarray):
    """Shaped boxes' half sizes (m) per sim, with the bounds MuJoCo culls
    contacts by (geom_rbound: broadphase and sphere test; geom_aabb and the
    body's bounding volume: midphase) as its compiler writes them for a box;
    only the sims whose sizes changed are written."""
    g = self.shaped
    rows = (np.arange(b.nsim) if ids is None else ids)[:, None]
    want = _exact(size, self.size0)  # (n, k, 3)
    sizes = b.expand("geom_size")
    changed = np.any(sizes[rows, g] != want, axis=(1, 2))
    if not np.any(changed):
      return
    r, want = rows[changed], want[changed]
    sizes[r, g] = want
    b.expand("geom_rbound")[r, g] = _box_rbound(want)
    b.expand("geom_aabb")[r, g, 3:] = want
    if self._leaves.size:
      b.expand("bvh_aabb")[r, self._leaves, 3:] = want[:, self._has_leaf]

  # -- outputs ---------------------------------------------------------------

  def _outputs(self, b, ids, sense: bool, lidar_in=None):
    n = b.nsim if ids is None else len(ids)
    sel = (lambda a: a) if ids is None else (lambda a: a[ids])
    f32 = lambda a: np.asarray(a, np.float32)
    state = self._read_state(b, ids)
    q, v = self._offset("qpos"), self._offset("qvel")
    qpos = f32(state[:, q:q + self.sizes["qpos"]])
    qvel = f32(state[:, v:v + self.sizes["qvel"]])
    if self.layout is not None:
      qpos = self.layout.to_full_qpos(qpos)
      qvel = self.layout.to_full_qvel(qvel)
    xmat = sel(b.bind("xmat")).reshape(n, -1, 3, 3)
    sd = sel(b.bind("sensordata"))
    toe = np.stack([-sd[:, a:a + 3] for a in self._toe_adr], axis=1)
    if sense and self._lidar_local is not None:
      lidar = self._cast(b, ids, xmat)
    elif lidar_in is not None:
      lidar = lidar_in
    else:
      lidar = np.zeros((n, sensors.num_rays(self.lidar_cfg)), np.float32)
    return (
        np.ascontiguousarray(state).view(np.uint32),
        qpos,
        qvel,
        f32(sel(b.bind("xpos"))),
        f32(xmat),
        f32(sel(b.bind("geom_xpos"))),
        f32(sel(b.bind("geom_xmat"))).reshape(n, -1, 3, 3),
        f32(toe),
        f32(lidar),
    )

  def _offset(self, field: str) -> int:
    off = 0
    for f in self.fields:
      if f == field:
        return off
      off += self.sizes[f]
    raise KeyError(field)

  def _cast(self, b, ids, xmat) -> np.ndarray:
    """LiDAR distances from the trunk pose of the last substep, as CpuSim."""
    c = self.lidar_cfg
    trunk_rot = xmat[:, self.ids.trunk]  # (n, 3, 3)
    sites = b.bind("site_xpos")
    origins = (sites if ids is None else sites[ids])[:, list(self.ids.lidar_sites)]
    dirs = np.einsum("nij,srj->nsri", trunk_rot, self._lidar_local)
    pnt = np.broadcast_to(origins[:, :, None, :], dirs.shape)
    n, s, r, _ = dirs.shape
    dist, _ = b.ray(pnt.reshape(n, s * r, 3), dirs.reshape(n, s * r, 3),
                    geomgroup=self._group, flg_static=True, bodyexclude=-1,
                    ids=ids)
    return np.where((dist < 0) | (dist > c.max_range), c.max_range, dist)

  # -- calls -----------------------------------------------------------------

  def reset(self, qpos, ctrl, mocap_pos, mass, active, mocap_quat=None,
            geom_size=None):
    """Keyframe reset, then qpos / ctrl / mocap (and, with shaped boxes, the
    mocap quats and box sizes), then mj_forward, for the envs where `active`;
    the other rows of the result are zeros."""
    n = qpos.shape[0]
    out_zero = self._zeros(n)
    ids = np.flatnonzero(np.asarray(active)).astype(np.int32)
    if ids.size == 0:
      return out_zero
    qpos, ctrl = self._sim_qpos(qpos), self._sim_ctrl(ctrl)
    with self._lock:
      b = self._batch(n)
      self._set_masses(b, ids, np.asarray(mass)[ids])
      if self.shaped.size:
        self._set_sizes(b, ids, np.asarray(geom_size)[ids])
      b.reset(ids=ids, keyframe=np.zeros(len(ids), np.int32),
              stage=mujoco.mjtStage.mjSTAGE_NONE)
      b.bind("qpos")[ids] = np.asarray(qpos, np.float64)[ids]
      b.bind("qvel")[ids] = 0.0
      b.bind("ctrl")[ids] = np.asarray(ctrl, np.float64)[ids]
      b.bind("mocap_pos")[ids] = np.asarray(mocap_pos, np.float64)[ids]
      if self.shaped.size:
        b.bind("mocap_quat")[ids] = _exact(np.asarray(mocap_quat)[ids],
                                           self.quat0)
      b.forward(ids=ids)
      values = self._outputs(b, ids, sense=True)
    for full, part in zip(out_zero, values):
      full[ids] = part
    return out_zero

  def step(self, state, ctrl, mass, sense, lidar, geom_size=None, *,
           nstep: int):
    n = ctrl.shape[0]
    packed = np.ascontiguousarray(state).view(np.float64)
    sense = bool(np.any(sense))
    ctrl = self._sim_ctrl(ctrl)
    with self._lock:
      b = self._batch(n)
      self._write_state(b, None, packed)
      b.bind("ctrl")[...] = np.asarray(ctrl, np.float64)
      self._set_masses(b, None, np.asarray(mass))
      if self.shaped.size:
        self._set_sizes(b, None, np.asarray(geom_size))
      b.step(nstep=nstep)
      return self._outputs(b, None, sense, lidar_in=np.asarray(lidar))

  def _sim_qpos(self, qpos):
    """Full-model qpos as the simulated model's."""
    qpos = np.asarray(qpos)
    return qpos if self.layout is None else self.layout.to_variant_qpos(qpos)

  def _sim_ctrl(self, ctrl):
    ctrl = np.asarray(ctrl)
    return ctrl if self.layout is None else self.layout.to_variant_ctrl(ctrl)

  def _zeros(self, n: int):
    m = self.model
    return (
        np.zeros((n, 2 * self.nstate), np.uint32),
        np.zeros((n, self.nq), np.float32),
        np.zeros((n, self.nv), np.float32),
        np.zeros((n, m.nbody, 3), np.float32),
        np.zeros((n, m.nbody, 3, 3), np.float32),
        np.zeros((n, m.ngeom, 3), np.float32),
        np.zeros((n, m.ngeom, 3, 3), np.float32),
        np.zeros((n, 4, 3), np.float32),
        np.zeros((n, sensors.num_rays(self.lidar_cfg)), np.float32),
    )


def _flat_call(fn, per_env_ndim, args, out_ndim):
  """Runs `fn` on args flattened to one leading batch axis (vmap's
  broadcast_all may add several, or none for an unbatched call)."""
  lead = args[0].shape[: args[0].ndim - per_env_ndim[0]]
  n = int(np.prod(lead)) if lead else 1
  flat = [
      np.asarray(a).reshape((n,) + np.shape(a)[np.ndim(a) - k:])
      for a, k in zip(args, per_env_ndim)
  ]
  outs = fn(*flat)
  return tuple(
      o.reshape(lead + o.shape[1:]) for o, k in zip(outs, out_ndim)
  )


class MujocoPhysics:
  """C MuJoCo through `mujoco.batch`, called from JAX (see module doc)."""

  name = "mujoco"

  def __init__(self, model: mujoco.MjModel, ids: scene.Ids, lidar_cfg,
               nthread: int = 0, layout: variant.Layout | None = None,
               shaped_geoms=()):
    self.mj_model = cpu_model(model)
    self._ids = ids
    self._shaped = shaped_ids(model, shaped_geoms, layout)
    self._host = _Host(self.mj_model, ids, lidar_cfg, nthread, layout,
                       self._shaped)
    m = self.mj_model
    f32 = jp.float32
    self._shapes = CData(
        state=jax.ShapeDtypeStruct((2 * self._host.nstate,), jp.uint32),
        qpos=jax.ShapeDtypeStruct((self._host.nq,), f32),
        qvel=jax.ShapeDtypeStruct((self._host.nv,), f32),
        xpos=jax.ShapeDtypeStruct((m.nbody, 3), f32),
        xmat=jax.ShapeDtypeStruct((m.nbody, 3, 3), f32),
        geom_xpos=jax.ShapeDtypeStruct((m.ngeom, 3), f32),
        geom_xmat=jax.ShapeDtypeStruct((m.ngeom, 3, 3), f32),
        toe_force=jax.ShapeDtypeStruct((4, 3), f32),
        lidar=jax.ShapeDtypeStruct((sensors.num_rays(lidar_cfg),), f32),
    )
    self._out_ndim = tuple(len(s.shape) for s in self._shapes)

  @property
  def nthread(self) -> int:
    return self._host.nthread

  def bytes_per_env(self) -> int:
    """RAM one env costs on the C side plus its JAX copies (estimate: the
    state row, the bound outputs, per-env model fields, and the CData a
    jitted step keeps a few copies of)."""
    m = self.mj_model
    row = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION)
    outputs = 12 * (m.nbody + m.ngeom) + 3 * m.nsite + m.nsensordata
    model_fields = 4 * m.nbody
    if self._shaped.size:  # geom_size, geom_rbound, geom_aabb, bvh_aabb
      model_fields += 10 * m.ngeom + 6 * m.nbvh
    c_side = 8 * (row + outputs + model_fields)
    jax_side = 4 * sum(int(np.prod(s.shape)) for s in self._shapes)
    return c_side + 4 * jax_side

  def _call(self, host_fn, per_env_ndim, *args):
    def fn(*arrays):
      outs = _flat_call(host_fn, per_env_ndim, arrays, self._out_ndim)
      return CData(*outs)

    return jax.pure_callback(fn, self._shapes, *args,
                             vmap_method="broadcast_all")

  def _shaped_arg(self, value, model_value) -> tuple:
    """A per-env shape as a host argument: () without shaped boxes; None:
    the model's (exactly: `_exact`)."""
    if not self._shaped.size:
      return ()
    return (jp.asarray(model_value if value is None else value, jp.float32),)

  def reset(self, qpos, ctrl, mocap_pos, mass, active=None, *,
            mocap_quat=None, geom_size=None):
    active = jp.ones((), bool) if active is None else active
    check_shape_args(self._shaped, mocap_quat, geom_size)
    shapes = (self._shaped_arg(mocap_quat, self._host.quat0)
              + self._shaped_arg(geom_size, self._host.size0))
    return self._call(
        self._host.reset, (1, 1, 2, 0, 0) + (2,) * len(shapes),
        qpos, ctrl, mocap_pos, jp.asarray(mass, jp.float32),
        jp.asarray(active, bool), *shapes,
    )

  def step(self, data: CData, ctrl, mass, nstep: int, sense=None, *,
           geom_size=None):
    sense = jp.zeros((), bool) if sense is None else sense
    check_shape_args(self._shaped, geom_size=geom_size)
    shapes = self._shaped_arg(geom_size, self._host.size0)
    host = functools.partial(self._host.step, nstep=nstep)
    return self._call(
        host, (1, 1, 0, 0, 1) + (2,) * len(shapes),
        data.state, jp.asarray(ctrl, jp.float32),
        jp.asarray(mass, jp.float32), jp.asarray(sense, bool), data.lidar,
        *shapes,
    )

  def readings(self, data: CData, lidar: bool = True, *,
               geom_size=None) -> sensors.Readings:
    """Readings of `data`; its rays were cast in C on the sizes of the call
    that made it (`lidar` and `geom_size` are moot)."""
    del lidar
    check_shape_args(self._shaped, geom_size=geom_size)
    ids = self._ids
    return sensors.Readings(
        pos=data.xpos[ids.trunk],
        rot=data.xmat[ids.trunk],
        lin_vel=data.qvel[0:3],
        ang_vel_body=data.qvel[3:6],
        joint_pos=data.qpos[jp.asarray(ids.walk_qpos)],
        joint_vel=data.qvel[jp.asarray(ids.walk_dof)],
        toe_force=data.toe_force,
        toe_pos=data.xpos[jp.asarray(ids.toe_bodies)],
        seat_rot=data.xmat[ids.seat_body],
        lidar=data.lidar,
        chair_pos=data.qpos[jp.asarray(ids.chair_qpos)],
    )

  def lidar(self, data: CData, *, geom_size=None) -> jax.Array:
    """(R,) LiDAR distances (m) cast in C with the last sensing step, on its
    sizes (`geom_size` is moot)."""
    check_shape_args(self._shaped, geom_size=geom_size)
    return data.lidar
