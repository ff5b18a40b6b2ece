"""What the seat suspension passes on, and what is left (issue 18).

  python experiments/seat_suspension/seat_suspension.py rig [--hz 1 2.5 5 10]
  python experiments/seat_suspension/seat_suspension.py episode --task ascent
      [--seed 0] [--no-suspension] [--policy models/policies/ascent]

`rig`: the suspension's own plant (RIG: a heavy mount on a stiff vertical
servo, the 65 kg seat on the spring; tests/test_suspension.py uses it too)
driven by a
2 cm sinusoidal mount motion; prints the seat's vertical acceleration over
the mount's (transmissibility) per frequency, measured in C MuJoCo and as
the textbook formula gives it for the config's natural frequency and
damping ratio.

`episode`: one episode of a policy at full difficulty (quadchair.evaluate's
Worker, C MuJoCo, the chair's seat-tilt levelling on) that records, at
every physics step, the vertical acceleration at the chair arm's pivot on
the trunk and at the seat, and the angular acceleration of the trunk and
the seat; prints their ISO 2631-1 Wk-weighted r.m.s. (vertical) and r.m.s.
(angular), so it shows how much of the seat's a_w z the spring removed
and how much the seat's pitching leaves.
"""

import argparse
import math
import pathlib
import sys

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from quadchair import compat  # pylint: disable=wrong-import-position

compat.import_mjx_quietly()

from quadchair import comfort  # pylint: disable=wrong-import-position
from quadchair import evaluate  # pylint: disable=wrong-import-position
from quadchair import suspension  # pylint: disable=wrong-import-position


# A heavy mount on a stiff vertical servo, and a 65 kg seat on it with the
# scene's seat-tilt joint: the suspension's own plant, driven by a
# prescribed mount motion instead of a gait.
RIG = """
<mujoco>
  <compiler angle="radian"/>
  <option timestep="0.001"/>
  <worldbody>
    <body name="mount">
      <joint name="mount" type="slide" axis="0 0 1"/>
      <geom type="box" size="0.2 0.2 0.02" mass="1000" contype="0"
            conaffinity="0"/>
      <body name="chair_seat" pos="0 0 0.06">
        <joint name="chair_seat_tilt" axis="0 1 0" range="-0.7854 0"
               damping="100"/>
        <geom type="box" size="0.22 0.22 0.1" mass="65" contype="0"
              conaffinity="0"/>
        <site name="seat" pos="0 0 0.1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="mount" joint="mount" kp="1e7" kv="2e5"/>
    <position name="chair_seat_tilt" joint="chair_seat_tilt" kp="10000"/>
  </actuator>
</mujoco>
"""


def rig_accelerations(sprung: bool, hz: float, amplitude: float = 0.02,
                      seconds: float = 6.0):
  """(mount, seat) vertical acceleration r.m.s. (m/s^2) over the last
  half of a sinusoidal mount motion of `amplitude` m at `hz`."""
  spec = mujoco.MjSpec.from_string(RIG)
  c = suspension.default_config()
  if sprung:
    suspension.add_to_spec(spec, c)
  m = spec.compile()
  d = mujoco.MjData(m)
  seat, mount = m.body("chair_seat").id, m.body("mount").id
  act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, suspension.JOINT)
  steps = int(seconds / m.opt.timestep)
  acc = np.zeros((steps, 2))
  for i in range(steps):
    t = i * m.opt.timestep
    d.ctrl[0] = amplitude * math.sin(2 * math.pi * hz * t)
    if sprung:
      d.ctrl[act] = 65.0 * suspension.G
    mujoco.mj_step(m, d)
    mujoco.mj_rnePostConstraint(m, d)
    acc[i] = d.cacc[mount, 5], d.cacc[seat, 5]
  half = acc[steps // 2:]
  return np.std(half, axis=0)


def rig_table(freqs) -> str:
  c = suspension.default_config()
  lines = ["| mount motion Hz | seat / mount acceleration, C MuJoCo |"
           " formula |", "| --- | --- | --- |"]
  for hz in freqs:
    mount, seat = rig_accelerations(True, hz)
    w = hz / c.natural_hz
    two_zw = 2 * c.damping_ratio * w
    formula = math.sqrt((1 + two_zw ** 2) / ((1 - w * w) ** 2 + two_zw ** 2))
    lines.append(f"| {hz:g} | {seat / mount:.3f} | {formula:.3f} |")
  return "\n".join(lines)


def episode(policy, task: str, seed: int, sprung: bool) -> str:
  extra = (("chair.tilt_leveling", "True"),)
  if sprung:
    extra += (("chair.suspension.enabled", "True"),)
  worker = evaluate.Worker(policy, evaluate.Scenario(task, extra=extra))
  m = worker.sim.model
  bodies = {"trunk": m.body("trunk").id, "arm pivot": m.body("chair_arm").id,
            "seat": m.body("chair_seat").id}
  lin = {n: [] for n in bodies}
  ang = {n: [] for n in bodies}
  acc = np.zeros(6)
  step = worker.sim.step

  def recording_step(action, after_physics=None):
    def both(d):
      mujoco.mj_rnePostConstraint(m, d)
      for n, b in bodies.items():
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_BODY, b, acc, 0)
        lin[n].append(acc[5])  # world z, m/s^2 (gravity offset removed below)
        ang[n].append(np.linalg.norm(acc[:3]))
      if after_physics is not None:
        after_physics(d)
    return step(action, after_physics=both)

  worker.sim.step = recording_step
  row = worker.episode(seed)
  fs = 1.0 / m.opt.timestep
  lines = [f"{task}, seed {seed}, suspension {'on' if sprung else 'off'}:"
           f" success {row['success']}, seat a_w z (seat site)"
           f" {row['seat_aw_z']:.2f} m/s^2",
           "| body origin | Wk a_w of world-vertical acceleration m/s^2 |"
           " angular acceleration r.m.s. rad/s^2 |", "| --- | --- | --- |"]
  for n in bodies:
    z = np.asarray(lin[n])
    aw = float(comfort.rms(comfort.weight(z - np.mean(z), fs, "Wk")))
    lines.append(f"| {n} | {aw:.2f} |"
                 f" {float(np.sqrt(np.mean(np.square(ang[n])))):.1f} |")
  return "\n".join(lines)


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  sub = p.add_subparsers(dest="cmd", required=True)
  r = sub.add_parser("rig", help="transmissibility on a prescribed motion")
  r.add_argument("--hz", type=float, nargs="+", default=[1.0, 2.5, 5.0, 10.0])
  e = sub.add_parser("episode", help="what one episode's seat still feels")
  e.add_argument("--task", choices=("ascent", "descent"), required=True)
  e.add_argument("--seed", type=int, default=0)
  e.add_argument("--no-suspension", action="store_true")
  e.add_argument("--policy", type=pathlib.Path, default=None)
  args = p.parse_args(argv)
  if args.cmd == "rig":
    if any(hz <= 0 for hz in args.hz):
      raise SystemExit("--hz: frequencies must be > 0")
    print(rig_table(args.hz))
    return 0
  policy = args.policy or ROOT / "models/policies" / args.task
  print(episode(policy, args.task, args.seed, not args.no_suspension))
  return 0


if __name__ == "__main__":
  sys.exit(main())
