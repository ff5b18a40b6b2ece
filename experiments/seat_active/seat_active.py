"""The active seat (issue 18): skyhook tilt and skyhook suspension.

  python experiments/seat_active/seat_active.py rig
  python experiments/seat_active/seat_active.py sweep --task ascent
      [--episodes 10] [--policy models/policies/ascent]
      [--group vertical|horizontal]
  python experiments/seat_active/seat_active.py chain --task ascent
      [--setting ROW]

`rig`: the chair's seat on a mount that a prescribed motion pitches or
heaves (RIG, C MuJoCo at the env's 5 ms step, the controllers called each
step as the env calls them: `chair.targets` for the tilt,
`suspension.seat_velocity_step` and `active_force` for the slide). Prints
the seat's pitch acceleration against the mount's with the tilt servo
passive and as a skyhook, and the seat's vertical acceleration against the
mount's (transmissibility) with the passive and the skyhook suspension.
tests/test_seat_active.py checks the same rig.

`sweep`: a policy at full difficulty (quadchair.evaluate's Worker, C
MuJoCo) under each chair setting of a group (GROUPS): `vertical`, from the
passive-spring chair (tilt levelling, passive 0.5 Hz spring) to the
presets' active seat; `horizontal`, that active seat with the seat's
fore-aft and lateral slides (`chair.suspension.fore_aft_hz`, `lateral_hz`;
experiments/seat_horizontal/README.md; the presets since: fore-aft 1 Hz, +-12
cm). Prints a markdown table of success, seat a_w z (ISO 2631-1
Wk, r.m.s. over the episode, in the seat's own axes), a_w x and y (Wd),
the comfort vector sum a_v, the seat's pitch from its set posture on the
flight, the slides' peak travel and the time they spent on their stops.

`chain`: one episode under one setting of a group, the seat's ISO 2631-1
a_w measured along the chain trunk -> chair arm -> seat, and the seat's
weighted horizontal spectra's peaks: where the fore-aft shaking comes from.
"""

import argparse
import math
import pathlib
import sys

import jax
import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import chair  # pylint: disable=wrong-import-position
from quadchair import suspension  # pylint: disable=wrong-import-position

DT = 0.005  # s, the env's physics and control step
# A heavy mount on stiff servos in heave and pitch, the 65 kg seat on the
# scene's seat-tilt joint (its damping and servo) with its centre of mass
# ahead of and above the joint, as the passenger's is.
RIG = f"""
<mujoco>
  <compiler angle="radian"/>
  <option timestep="{DT}" integrator="implicitfast"/>
  <worldbody>
    <body name="mount">
      <joint name="heave" type="slide" axis="0 0 1"/>
      <joint name="pitch" axis="0 1 0"/>
      <geom type="box" size="0.3 0.2 0.02" mass="1000" contype="0"
            conaffinity="0"/>
      <body name="chair_seat" pos="0 0 0.06">
        <joint name="chair_seat_tilt" axis="0 1 0" range="-0.7854 0"
               damping="100"/>
        <geom type="box" size="0.2 0.2 0.2" pos="0.1 0 0.2" mass="65"
              contype="0" conaffinity="0"/>
        <site name="seat" pos="0.18 0 0.05"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="heave" joint="heave" kp="1e7" kv="2e5"/>
    <position name="pitch" joint="pitch" kp="3e5" kv="6e3"/>
    <position name="chair_seat_tilt" joint="chair_seat_tilt" kp="10000"
              forcerange="-1000 1000"/>
  </actuator>
</mujoco>
"""
RECLINE = 0.35  # rad: the presets' set posture, mid-range of the tilt joint


def rig_model(suspension_cfg=None) -> mujoco.MjModel:
  spec = mujoco.MjSpec.from_string(RIG)
  if suspension_cfg is not None:
    suspension.add_to_spec(spec, suspension_cfg)
  return spec.compile()


def rig_run(tilt_skyhook: float, suspension_cfg=None, heave=(0.0, 1.0),
            pitch=(0.0, 1.0), seconds: float = 6.0, ramp: float = 0.0):
  """Runs the rig; `heave` (m, Hz) and `pitch` (rad, Hz) are the mount's
  sinusoidal motions, `ramp` (m/s) a steady rise added to the heave.

  Returns a dict of r.m.s. over the last half: mount and seat-site vertical
  acceleration (m/s^2), mount and seat pitch acceleration (rad/s^2), and
  the slide's largest deflection over the run and its last (m; 0 without
  the suspension).
  """
  m = rig_model(suspension_cfg)
  d = mujoco.MjData(m)
  c = chair.default_config()
  c.recline, c.tilt_leveling, c.tilt_skyhook = RECLINE, True, tilt_skyhook
  seat, mount, site = (m.body("chair_seat").id, m.body("mount").id,
                       m.site("seat").id)
  tilt = m.joint(suspension.TILT_JOINT)
  slide = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, suspension.JOINT)
  slide_dof = int(m.jnt_dofadr[slide]) if slide >= 0 else -1
  plant = chair.Plant(
      arm_qpos=-1, arm_dof=-1, tilt_dof=int(tilt.dofadr[0]),
      trunk_pitch_dof=int(m.joint("pitch").dofadr[0]), trunk_vel_dof=-1,
      seat_body=seat,
      slide_dof=slide_dof, seat_parent=int(m.body_parentid[seat]),
      horizontal_dirs=np.zeros((3, 0)),
      tilt_damping=float(m.dof_damping[tilt.dofadr[0]]),
      tilt_kp=float(m.actuator_gainprm[m.actuator(tilt.name).id, 0]))
  act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, suspension.JOINT)
  slide_damping = float(m.dof_damping[slide_dof]) if slide >= 0 else 0.0
  tilt_target = jax.jit(
      lambda pitch, fb: chair.targets(c, 0.0, pitch, False, fb, plant)[3])
  spring = suspension_cfg
  velocity_step = jax.jit(lambda z, prev, low, started: (
      suspension.seat_velocity_step(spring, z, prev, low, DT, started)))
  steps = int(seconds / DT)
  rows = np.zeros((steps, 5))
  d.qpos[tilt.qposadr[0]] = -RECLINE
  mujoco.mj_forward(m, d)
  prev_z, v_low = 0.0, 0.0
  for i in range(steps):
    t = i * DT
    d.ctrl[0] = heave[0] * math.sin(2 * math.pi * heave[1] * t) + ramp * t
    d.ctrl[1] = pitch[0] * math.sin(2 * math.pi * pitch[1] * t)
    nose_up = -d.qpos[m.joint("pitch").qposadr[0]]
    fb = chair.Feedback(
        arm_angle=0.0, carrier_rate=d.qvel[plant.trunk_pitch_dof],
        tilt_rate=d.qvel[plant.tilt_dof], seat_z=d.xpos[seat, 2],
        stroke_rate=d.qvel[slide_dof] if slide >= 0 else 0.0,
        horizontal_axes=np.zeros((3, 0)), trunk_vel=np.zeros(3))
    d.ctrl[2] = float(tilt_target(nose_up, fb))
    if act >= 0:
      v_hp, v_low = velocity_step(fb.seat_z, prev_z, v_low, i > 0)
      prev_z = float(fb.seat_z)
      d.ctrl[act] = float(suspension.active_force(
          suspension_cfg, 65.0 * suspension.G, v_hp, fb.stroke_rate,
          slide_damping))
    mujoco.mj_step(m, d)
    mujoco.mj_kinematics(m, d)
    seat_rot = d.xmat[seat].reshape(3, 3)
    rows[i] = (d.xpos[mount, 2], d.site_xpos[site, 2],
               -d.qpos[m.joint("pitch").qposadr[0]],
               math.atan2(seat_rot[2, 0], seat_rot[2, 2]),
               d.qpos[m.jnt_qposadr[slide]] if slide >= 0 else 0.0)
  # Accelerations from the motion itself (second differences): the servos'
  # step-to-step force jitter at 5 ms is in qacc, not in how things move.
  acc = np.diff(rows[steps // 2:, :4], n=2, axis=0) / DT ** 2
  rms = np.sqrt(np.mean(np.square(acc), axis=0))
  return {"mount_z": rms[0], "seat_z": rms[1], "mount_pitch": rms[2],
          "seat_pitch": rms[3], "stroke_max": float(np.max(np.abs(rows[:, 4]))),
          "stroke_end": float(rows[-1, 4])}


def spring_config(skyhook: float, natural_hz: float = 0.8,
                  stroke: float = 0.15):
  c = suspension.default_config()
  c.enabled, c.natural_hz, c.stroke, c.skyhook = True, natural_hz, stroke, skyhook
  return c


def rig_tables(freqs) -> str:
  lines = ["| mount pitching +-2 deg, Hz | seat / mount pitch acceleration,"
           " tilt servo | tilt skyhook 1000 N m s/rad |", "| --- | --- | --- |"]
  for hz in freqs:
    row = [rig_run(s, pitch=(math.radians(2.0), hz)) for s in (0.0, 1000.0)]
    lines.append(f"| {hz:g} | " + " | ".join(
        f"{r['seat_pitch'] / r['mount_pitch']:.3f}" for r in row) + " |")
  lines += ["", "| mount heave +-2 cm, Hz | seat / mount vertical"
            " acceleration: 0.5 Hz passive (shipped) | 0.8 Hz passive |"
            " 0.8 Hz skyhook 200 N s/m (presets) | 0.8 Hz skyhook 300 |",
            "| --- | --- | --- | --- | --- |"]
  for hz in freqs:
    cfgs = (spring_config(0.0, 0.5, 0.1), spring_config(0.0),
            spring_config(200.0), spring_config(300.0))
    row = [rig_run(0.0, s, heave=(0.02, hz)) for s in cfgs]
    lines.append(f"| {hz:g} | " + " | ".join(
        f"{r['seat_z'] / r['mount_z']:.3f}" for r in row) + " |")
  return "\n".join(lines)


# name -> env overrides on the shipped policies' chair (SHIPPED: recline
# 20 deg, tilt levelling, the passive 0.5 Hz, +-10 cm spring), each row
# adding to the one before; the last but one is the presets' active seat.
TILT = (("chair.tilt_skyhook", "1000"),)
SPRING = TILT + (("chair.suspension.natural_hz", "0.8"),
                 ("chair.suspension.stroke", "0.15"))
SKYHOOK = SPRING + (("chair.suspension.skyhook", "300"),)
RECLINED = SKYHOOK + (("chair.recline", "0.2"),)
SETTINGS = {
    "shipped chair": (),
    "+ tilt skyhook 1000 N m s/rad": TILT,
    "+ spring 0.8 Hz, +-15 cm": SPRING,
    "+ suspension skyhook 300 N s/m": SKYHOOK,
    "+ recline 11.5 deg": RECLINED,
    "+ suspension skyhook 200 instead (presets)": RECLINED + (
        ("chair.suspension.skyhook", "200"),),
    "tilt and suspension skyhook 300 on the shipped spring": TILT + (
        ("chair.suspension.skyhook", "300"),),
}
SHIPPED = (("chair.recline", "0.35"), ("chair.tilt_leveling", "True"),
           ("chair.tilt_skyhook", "0"), ("chair.suspension.enabled", "True"),
           ("chair.suspension.natural_hz", "0.5"),
           ("chair.suspension.stroke", "0.1"),
           ("chair.suspension.skyhook", "0"))


# The active seat of experiments/seat_active/README.md (the presets before the
# fore-aft spring), spelt out so that a policy trained with another chair
# is evaluated with it too.
ACTIVE = SHIPPED + RECLINED + (("chair.suspension.skyhook", "200"),)
FORE_AFT = (("chair.suspension.fore_aft_hz", "0.5"),)
STIFF = (("chair.suspension.fore_aft_hz", "1.0"),)
LONG = (("chair.suspension.horizontal_stroke", "0.12"),)
FOLLOW = (("chair.suspension.horizontal_follow_hz", "0.6"),)
HORIZONTAL = {
    "active seat": (),
    "+ fore-aft 0.5 Hz": FORE_AFT,
    "+ fore-aft 0.5 Hz, follow 0.6 Hz": FORE_AFT + FOLLOW,
    "+ fore-aft 0.7 Hz, +-12 cm": (("chair.suspension.fore_aft_hz", "0.7"),)
                                  + LONG,
    "+ fore-aft 1 Hz": STIFF,
    "+ fore-aft 1 Hz, +-12 cm": STIFF + LONG,
    "+ fore-aft 1 Hz, +-12 cm, follow 0.6 Hz": STIFF + LONG + FOLLOW,
    "+ fore-aft and lateral 0.5 Hz": FORE_AFT + (
        ("chair.suspension.lateral_hz", "0.5"),),
}
GROUPS = {"vertical": (SHIPPED, SETTINGS), "horizontal": (ACTIVE, HORIZONTAL)}


def _worst(rows, key) -> str:
  v = np.array([r[key] for r in rows], float)
  return "-" if np.isnan(v).all() else f"{np.mean(v):.2f} ({np.max(v):.2f})"


def sweep(policy, task: str, episodes: int, group: str = "vertical") -> str:
  from quadchair import evaluate  # pylint: disable=import-outside-toplevel

  base, settings = GROUPS[group]
  lines = [f"{task}, {policy}, {episodes} episodes at full difficulty:", "",
           "| chair | success | seat a_w z m/s^2 mean (worst) |"
           " seat a_w x (Wd) | a_w y (Wd) | a_v mean (worst) |"
           " flight seat pitch from set, peak deg mean (worst) |"
           " slide peak x / z, of stroke (worst) | s on the stops |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
  for name, extra in settings.items():
    worker = evaluate.Worker(policy, evaluate.Scenario(task,
                                                       extra=base + extra))
    rows = [worker.episode(seed) for seed in range(episodes)]
    aw = [r["seat_aw_z"] for r in rows]
    av = [r["seat_av"] for r in rows]
    flight = [r["seat_pitch_from_set_flight_peak_deg"] for r in rows]
    lines.append(
        f"| {name} | {sum(bool(r['success']) for r in rows)}/{episodes} |"
        f" {np.mean(aw):.2f} ({np.max(aw):.2f}) |"
        f" {np.mean([r['seat_aw_x'] for r in rows]):.2f} |"
        f" {np.mean([r['seat_aw_y'] for r in rows]):.2f} |"
        f" {np.mean(av):.2f} ({np.max(av):.2f}) |"
        f" {np.nanmean(flight):.1f} ({np.nanmax(flight):.1f}) |"
        f" {_worst(rows, 'seat_stroke_x_peak')} /"
        f" {_worst(rows, 'seat_stroke_z_peak')} |"
        f" {np.mean([r['seat_on_stops_s'] for r in rows]):.2f} |")
  return "\n".join(lines)


CHAIN = (("trunk", "trunk"), ("chair arm", "chair_arm"),
         ("seat body", "chair_seat"))


def chain(policy, task: str, group: str, setting: str) -> str:
  """ISO 2631-1 a_w along the chain trunk -> chair arm -> seat for one
  episode (seed 0) of `policy` under a sweep setting: each body origin's
  acceleration (second difference of its position over the 5 ms physics
  steps) in the seat's axes, Wd / Wd / Wk weighted, beside the seat
  accelerometer's; and the seat's weighted fore-aft and lateral spectra's
  largest peaks."""
  from quadchair import comfort  # pylint: disable=import-outside-toplevel
  from quadchair import evaluate  # pylint: disable=import-outside-toplevel

  base, settings = GROUPS[group]
  worker = evaluate.Worker(policy, evaluate.Scenario(
      task, extra=base + settings[setting]))
  sim = worker.sim
  m = sim.model
  site = m.sensor_objid[m.sensor(comfort.SEAT_ACC_SENSOR).id]
  bodies = [m.body(name).id for _, name in CHAIN]
  pos, rot, probe = [], [], []

  def record(d):
    pos.append([d.xpos[b].copy() for b in bodies])
    rot.append(d.site_xmat[site].reshape(3, 3).copy())
    probe.append(worker._seat.acceleration(d))  # pylint: disable=protected-access

  obs = sim.reset(jax.random.PRNGKey(0))
  while True:
    obs, out, _ = sim.step(worker._policy(obs), after_physics=record)  # pylint: disable=protected-access
    if bool(out["done"]):
      break
  dt = m.opt.timestep
  fs = 1.0 / dt

  def weighted(acc):  # (n, 3) in the seat's axes -> a_w x, y, z
    return [comfort.rms(comfort.weight(acc[:, i], fs, kind))
            for i, kind in enumerate(comfort.SEAT_AXES)]

  rot = np.array(rot)
  lines = [f"{task}, {policy}, {setting}, seed 0"
           f" (success {bool(out['success'])}, {len(probe) * dt:.2f} s):", "",
           "| point | a_w x (Wd) | a_w y (Wd) | a_w z (Wk) |",
           "| --- | --- | --- | --- |"]
  p = np.array(pos)
  for i, (label, _) in enumerate(CHAIN):
    acc = np.gradient(np.gradient(p[:, i], dt, axis=0), dt, axis=0)
    row = weighted(np.einsum("nji,nj->ni", rot, acc))
    lines.append(f"| {label} | " + " | ".join(f"{v:.2f}" for v in row) + " |")
  seat = np.array(probe)
  lines.append("| seat accelerometer | "
               + " | ".join(f"{v:.2f}" for v in weighted(seat)) + " |")
  freq = np.fft.rfftfreq(len(seat), dt)
  gain = comfort.response("Wd", np.maximum(freq, 1e-3))
  for i, axis in ((0, "fore-aft"), (1, "lateral")):
    x = seat[:, i] - seat[:, i].mean()
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x)))) * gain
    top = freq[np.argsort(spec)[-4:][::-1]]
    lines.append(f"\nseat {axis}: Wd-weighted spectrum's largest peaks at "
                 + ", ".join(f"{f:.2f}" for f in top) + " Hz")
  return "\n".join(lines)


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  sub = p.add_subparsers(dest="cmd", required=True)
  r = sub.add_parser("rig", help="the controllers on a prescribed motion")
  r.add_argument("--hz", type=float, nargs="+", default=[1.0, 2.5, 5.0, 10.0])
  s = sub.add_parser("sweep", help="a policy under each chair setting")
  s.add_argument("--task", choices=("ascent", "descent"), required=True)
  s.add_argument("--episodes", type=int, default=10)
  s.add_argument("--policy", type=pathlib.Path, default=None)
  s.add_argument("--group", choices=tuple(GROUPS), default="vertical")
  c = sub.add_parser("chain", help="a_w from the trunk to the seat")
  c.add_argument("--task", choices=("ascent", "descent"), required=True)
  c.add_argument("--policy", type=pathlib.Path, default=None)
  c.add_argument("--group", choices=tuple(GROUPS), default="horizontal")
  c.add_argument("--setting", default="active seat",
                 help="a row name of the group (default: %(default)s)")
  args = p.parse_args(argv)
  if args.cmd == "rig":
    if any(hz <= 0 for hz in args.hz):
      raise SystemExit("--hz: frequencies must be > 0")
    print(rig_tables(args.hz))
    return 0
  policy = args.policy or ROOT / "models/policies" / args.task
  if args.cmd == "chain":
    if args.setting not in GROUPS[args.group][1]:
      raise SystemExit(f"--setting {args.setting!r}: use one of"
                       f" {list(GROUPS[args.group][1])}")
    print(chain(policy, args.task, args.group, args.setting))
    return 0
  if args.episodes < 1:
    raise SystemExit("--episodes: use 1 or more")
  print(sweep(policy, args.task, args.episodes, args.group))
  return 0


if __name__ == "__main__":
  sys.exit(main())
