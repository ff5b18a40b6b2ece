"""Seat suspension (ours, issue 18): the seat rides a soft, levelled spring.

The trot shakes the trunk at 2-10 Hz, where ISO 2631-1's Wk weighs most,
and a seat bolted to the chair passes all of it to the passenger (a_w z
8-11 m/s^2 with the shipped policies). A seat on a spring whose natural
frequency lies well below that band passes little of it: the suspension of
a truck or tractor seat, and the passive form of the ideal lift bounded in
experiments/seat_lift/README.md.

Model (`add_to_spec`, at load time, only where `enabled`; without it the
model is the MJCF's own): a slide joint `chair_suspension` first in the
seat body, before the seat tilt, along the chair-yaw frame's z (upright
once the arm has levelled the chair). It carries the seat, backrest,
footrest, armrests and passenger, and it needs room: the seat body is
raised by the stroke, so at full compression it sits where the MJCF puts
it, just above the chair's yaw disc. The joint is a spring-damper, stiffness
k = m0 (2 pi f)^2 and damping 2 zeta m0 (2 pi f) for the MJCF's sprung mass
m0 (65 kg with the 57 kg passenger), with end stops `stroke` below and
`rebound_stroke` above mid stroke (experiments/seat_stroke/README.md). A
force actuator beside it (`leveling_force`) carries the sprung weight along the
slide, so the spring sits at mid stroke for any passenger: an air spring
whose pressure is set for the load, as seat suspensions level. It acts
between seat and chair, so the robot carries the passenger's weight as
before; only the dynamic part is filtered.

`skyhook` (> 0) makes the actuator active (experiments/seat_active/README.md):
it also cancels the passive damper (+ c_p times the slide's rate) and damps the
seat's own vertical velocity in the world instead, the skyhook damper of active
seat and vehicle suspensions (Karnopp 1974), which damps the resonance without
passing the chair's fast motion on as a relative damper does. The velocity is
the seat height's rate, high-passed at `skyhook_hp_hz` so the flight's steady
climb or drop is not resisted. The passive damper stays in the model: with the
actuator off it is a passive suspension.

`fore_aft_hz` / `lateral_hz` (> 0) add the seat's horizontal isolation
(experiments/seat_horizontal/README.md): a slide along the chair-yaw
frame's x / y before the vertical one, a passive spring-damper at that
natural frequency (`horizontal_damping_ratio`, end stops at
+-`horizontal_stroke`), and a force actuator that cancels gravity's pull
along it (`horizontal_force`; the trunk's pitch and roll tilt the slide,
and without it the seat would slide downhill); `horizontal_follow_hz` also
feeds the chair's low-passed acceleration forward, so the seat follows the
robot's speed changes. The trot's surge (3-4 Hz) passes little through a
1 Hz spring; the speed changes within a stride (0.5-2 Hz, where Wd weighs
most) pass, and at 0.5 Hz they run the seat into its stops. The lateral
spring makes the seat's sway worse (the seat rolls with the chair whatever
slides under it). The presets: fore-aft 1 Hz, +-12 cm, no lateral, no
follow. `fore_aft_rest` moves where the fore-aft spring rests on its slide
(the stops stay): set back, it keeps the passenger's feet off a steep
flight's nosings (experiments/steep_clearance/README.md); 0: the centre.
`rest_raise` likewise rests the vertical spring above mid stroke, so the
seat rides higher (the levelling force is the same: the weight).

Earlier prototypes with a stiff servo tracking a low-passed height
(experiments/seat_lift/seat_lift_prototype_{1,2}.patch) fought the chair
arm's servo; a spring with no servo in the loop cannot.
"""

import math

import jax.numpy as jp
import ml_collections
import mujoco
import numpy as np

JOINT = "chair_suspension"
HORIZONTAL = ("chair_suspension_x", "chair_suspension_y")  # fore-aft, lateral
TILT_JOINT = "chair_seat_tilt"  # re-made after the suspension, unchanged
G = 9.81  # m/s^2
# The tilt joint's attributes copied when it is re-made after the slide.
_JOINT_FIELDS = (
    "actfrclimited", "actfrcrange", "actgravcomp", "align", "armature",
    "axis", "damping", "frictionloss", "group", "limited", "margin", "pos",
    "range", "ref", "solimp_friction", "solimp_limit", "solref_friction",
    "solref_limit", "springdamper", "springref", "stiffness", "type",
    "userdata",
)


def default_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.enabled = False
  c.natural_hz = 0.5  # Hz, with the MJCF's sprung mass
  c.damping_ratio = 0.6  # of critical, relative (seat against chair)
  c.stroke = 0.1  # m, down from mid stroke (and up, unless rebound_stroke)
  # m up from mid stroke; 0: the same as `stroke`. The seat body is raised
  # by `stroke` only, so a longer rebound costs no seat height.
  c.rebound_stroke = 0.0
  c.force_max = 2000.0  # N, the levelling actuator's range (0 .. max)
  # m, where the vertical spring rests above mid stroke: the seat rides
  # that much higher, its stops where they were; 0: mid stroke
  # (experiments/steep_clearance/README.md)
  c.rest_raise = 0.0
  c.skyhook = 0.0  # N s/m on the seat's world vertical velocity; 0: passive
  c.skyhook_hp_hz = 0.3  # Hz, high-pass on that velocity
  # Hz; > 0 also puts the seat on a passive fore-aft (lateral) spring, a
  # slide before the vertical one; 0: no such slide (the MJCF's seat).
  c.fore_aft_hz = 0.0
  c.lateral_hz = 0.0
  c.horizontal_damping_ratio = 0.6  # of critical, both
  c.horizontal_stroke = 0.08  # m, either way from centre, both
  # m, where the fore-aft spring rests on its slide (negative: back
  # towards the trunk's middle); 0: the slide's centre
  # (experiments/steep_clearance/README.md)
  c.fore_aft_rest = 0.0
  # Hz; > 0: the horizontal slides' actuators also carry the chair's own
  # acceleration low-passed at this frequency, so the seat follows the
  # robot's speed changes and only the faster shaking is filtered;
  # 0: gravity compensation only.
  c.horizontal_follow_hz = 0.0
  return c


def check(c) -> None:
  for name in ("natural_hz", "stroke", "force_max"):
    if not float(c[name]) > 0:
      raise ValueError(f"chair.suspension.{name}={c[name]}: use a value > 0")
  for name in ("damping_ratio", "rebound_stroke", "skyhook", "fore_aft_hz",
               "lateral_hz", "horizontal_damping_ratio",
               "horizontal_follow_hz"):
    if not float(c[name]) >= 0:
      raise ValueError(f"chair.suspension.{name}={c[name]}: use a value >= 0")
  if not float(c.horizontal_stroke) > 0:
    raise ValueError(f"chair.suspension.horizontal_stroke="
                     f"{c.horizontal_stroke}: use a value > 0")
  if not float(c.skyhook_hp_hz) > 0:
    raise ValueError(f"chair.suspension.skyhook_hp_hz={c.skyhook_hp_hz}:"
                     " use a value > 0")
  if not 0.0 <= c.rest_raise < travel(c)[1]:
    raise ValueError(
        f"chair.suspension.rest_raise={c.rest_raise} m: must lie in"
        f" [0, {travel(c)[1]}) (the slide's travel up from mid stroke)")
  if c.fore_aft_rest and not (
      c.fore_aft_hz > 0 and abs(c.fore_aft_rest) < c.horizontal_stroke):
    raise ValueError(
        f"chair.suspension.fore_aft_rest={c.fore_aft_rest} m: needs"
        " fore_aft_hz > 0 and must lie within +-horizontal_stroke"
        f" ({c.horizontal_stroke} m)")


def spring(c, sprung_mass: float, axis: str = "z") -> tuple[float, float]:
  """(stiffness N/m, damping N s/m) for the config and sprung mass (kg):
  the vertical spring's, or the fore-aft (`axis` "x") or lateral ("y")
  one's."""
  hz, zeta = {
      "z": (c.natural_hz, c.damping_ratio),
      "x": (c.fore_aft_hz, c.horizontal_damping_ratio),
      "y": (c.lateral_hz, c.horizontal_damping_ratio),
  }[axis]
  w = 2.0 * math.pi * float(hz)
  return sprung_mass * w * w, 2.0 * float(zeta) * sprung_mass * w


def travel(c) -> tuple[float, float]:
  """(down, up) m: the vertical slide's range from mid stroke."""
  return float(c.stroke), float(c.rebound_stroke or c.stroke)


def horizontal_slides(c) -> tuple[str, ...]:
  """The HORIZONTAL joints the config adds, in order (fore-aft first)."""
  return tuple(name for name, hz in zip(HORIZONTAL,
                                        (c.fore_aft_hz, c.lateral_hz))
               if hz > 0)


def add_to_spec(spec: mujoco.MjSpec, c) -> None:
  """Adds the slide, its spring and its levelling actuator to a scene spec
  (keyframes kept: the seat at mid stroke, or `rest_raise` above it, no
  levelling force); with `fore_aft_hz` / `lateral_hz` > 0 first the
  fore-aft / lateral slide (HORIZONTAL, along the chair-yaw frame's x / y:
  the seat's own fore-aft and lateral, whichever way the yaw turns it),
  passive springs centred at 0 (the fore-aft one at `fore_aft_rest`, where
  the keyframes put it) with a force actuator each for
  `horizontal_force`."""
  tilt = spec.joint(TILT_JOINT)
  saved = {f: getattr(tilt, f) for f in _JOINT_FIELDS}
  saved = {f: np.array(v) if isinstance(v, np.ndarray) else v
           for f, v in saved.items()}
  model = spec.compile()
  qpos_adr = model.joint(TILT_JOINT).qposadr[0]
  seat = model.joint(TILT_JOINT).bodyid[0]
  sprung = float(model.body_subtreemass[seat])
  stiffness, damping = spring(c, sprung)
  keys = [(k, np.asarray(k.qpos), np.asarray(k.ctrl)) for k in spec.keys]
  body = tilt.parent
  body.pos = np.asarray(body.pos) + [0.0, 0.0, c.stroke]
  spec.delete(tilt)
  horizontal = horizontal_slides(c)
  for name in horizontal:
    axis = "x" if name == HORIZONTAL[0] else "y"
    h_stiffness, h_damping = spring(c, sprung, axis)
    body.add_joint(
        name=name, type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[1.0, 0.0, 0.0] if axis == "x" else [0.0, 1.0, 0.0],
        range=[-c.horizontal_stroke, c.horizontal_stroke],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        stiffness=[h_stiffness, 0.0, 0.0], damping=[h_damping, 0.0, 0.0],
        springref=c.fore_aft_rest if axis == "x" else 0.0)
  down, up = travel(c)
  body.add_joint(
      name=JOINT, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
      range=[-down, up],
      limited=mujoco.mjtLimited.mjLIMITED_TRUE,
      stiffness=[stiffness, 0.0, 0.0], damping=[damping, 0.0, 0.0],
      springref=c.rest_raise)
  remade = body.add_joint(name=TILT_JOINT)
  for f, v in saved.items():
    setattr(remade, f, v)
  act = spec.add_actuator(name=JOINT, target=JOINT,
                          trntype=mujoco.mjtTrn.mjTRN_JOINT)
  act.set_to_motor()
  act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
  act.ctrlrange = [0.0, c.force_max]
  for name in horizontal:  # their gravity compensation (`horizontal_force`)
    act = spec.add_actuator(name=name, target=name,
                            trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_motor()
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [-c.force_max, c.force_max]
  for key, qpos, ctrl in keys:
    rest = [c.fore_aft_rest if n == HORIZONTAL[0] else 0.0
            for n in horizontal]
    key.qpos = np.insert(qpos, qpos_adr, [*rest, c.rest_raise])
    if len(ctrl):
      key.ctrl = np.append(ctrl, [0.0] * (1 + len(horizontal)))


def structure_mass(model: mujoco.MjModel, seat_body: int,
                   passenger_body: int) -> float:
  """kg the spring carries besides the passenger (seat, back, rests), from
  the model's body masses as they are now."""
  total = 0.0
  for b in range(model.nbody):
    a = b
    while a > seat_body:
      a = model.body_parentid[a]
    if a == seat_body and b != passenger_body:
      total += float(model.body_mass[b])
  return total


def leveling_force(sprung_mass, trunk_rot, arm_angle, xp=jp):
  """N along the slide that holds `sprung_mass` (kg) at mid stroke.

  The slide's axis is the chair-yaw frame's z: the trunk's z turned by the
  arm's pitch about the trunk's y (the yaw turns about that axis, the
  slider moves along x), so its world z component is
  R[2, 0] sin(arm) + R[2, 2] cos(arm) for the trunk's rotation R.
  `xp`: jax.numpy (the env) or numpy (C MuJoCo loops, `set_leveling`).
  """
  axis_z = (trunk_rot[2, 0] * xp.sin(arm_angle)
            + trunk_rot[2, 2] * xp.cos(arm_angle))
  return sprung_mass * G * xp.maximum(axis_z, 0.0)


def horizontal_force(sprung_mass, axes, chair_acc_low, xp=jp):
  """N along each horizontal slide: what carries `sprung_mass` (kg)
  against gravity along it and with the chair's low-passed acceleration
  `chair_acc_low` (m/s^2, world, `follow_step`); `axes` (3, k) the slides'
  world axes (`chair.Feedback.horizontal_axes`).

  The trunk's roll and pitch tilt the slides, and an uncompensated seat
  would slide downhill at g sin(tilt); the robot's speed changes (a gait
  ramping in, the flight's start) would push a seat on a soft spring onto
  its stops (at 0.5 Hz, 1 m/s^2 is 10 cm). With both carried, the springs
  only filter the faster shaking.
  """
  return sprung_mass * (G * axes[2] + xp.asarray(chair_acc_low) @ axes)


def follow_step(c, vel, prev_vel, acc_low, dt, started, xp=jp):
  """The chair's acceleration (m/s^2, world) from two trunk velocities
  `dt` s apart, low-passed at `horizontal_follow_hz` (0: stays 0);
  `started` False (the first control step; `prev_vel` may then be None):
  no new sample."""
  if not c.horizontal_follow_hz > 0:
    return xp.zeros(3)
  if prev_vel is None:
    prev_vel = vel
  acc = xp.where(started, (xp.asarray(vel) - xp.asarray(prev_vel)) / dt, 0.0)
  alpha = 1.0 - math.exp(-2.0 * math.pi * float(c.horizontal_follow_hz) * dt)
  return acc_low + alpha * (acc - acc_low)


def seat_velocity_step(c, seat_z, prev_z, v_low, dt, started):
  """The seat's vertical velocity (m/s) from two heights `dt` s apart,
  high-passed (`skyhook_hp_hz`): returns (high-passed, new low-passed
  state). `started` False (the episode's first step): the velocity is 0."""
  v = jp.where(started, (seat_z - prev_z) / dt, 0.0)
  alpha = 1.0 - math.exp(-2.0 * math.pi * float(c.skyhook_hp_hz) * dt)
  v_low = v_low + alpha * (v - v_low)
  return v - v_low, v_low


def active_force(c, leveling, seat_velocity_hp, stroke_rate,
                 passive_damping):
  """N along the slide: the levelling force, and with `skyhook` the passive
  damper cancelled (`passive_damping` N s/m times the slide's rate, m/s)
  and the seat's high-passed world velocity damped."""
  if not c.skyhook > 0:
    return leveling
  return (leveling + passive_damping * stroke_rate
          - c.skyhook * seat_velocity_hp)


def set_leveling(model, data, ids, structure_kg: float,
                 horizontal_axes=None, chair_acc_low=(0.0, 0.0, 0.0)
                 ) -> None:
  """Writes the levelling force for the model's passenger into a C MuJoCo
  `data.ctrl` (the trip's own phases), and where the seat has horizontal
  slides their `horizontal_force` for their world axes (`chair.feedback`)
  and the chair's low-passed acceleration; a no-op without the
  suspension."""
  if ids.suspension_act < 0:
    return
  sprung = structure_kg + model.body_mass[ids.passenger]
  data.ctrl[ids.suspension_act] = leveling_force(
      sprung, data.xmat[ids.trunk].reshape(3, 3),
      data.qpos[ids.chair_qpos[0]], np)
  if len(ids.horizontal_act):
    data.ctrl[ids.horizontal_act] = horizontal_force(
        sprung, np.asarray(horizontal_axes), np.asarray(chair_acc_low), np)
