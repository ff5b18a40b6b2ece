"""The active seat (chair.tilt_skyhook, chair.suspension.skyhook): on the
rig of experiments/seat_active/seat_active.py (C MuJoCo, 5 ms) it isolates
the seat from its mount's pitching and heave, and it does not sag on a
steady climb."""

import math

import numpy as np
import pytest

from conftest import load_experiment

from quadchair import chair
from quadchair import suspension

seat_active = load_experiment("seat_active/seat_active")


@pytest.mark.parametrize("hz", [2.5, 5.0])
def test_the_tilt_skyhook_holds_the_seat_still_while_its_mount_pitches(hz):
  pitching = (math.radians(2.0), hz)
  servo = seat_active.rig_run(0.0, pitch=pitching)
  sky = seat_active.rig_run(1000.0, pitch=pitching)
  # The levelling servo alone passes a part of the pitching on (its joint's
  # damping and its own dynamics); the skyhook passes almost none.
  assert servo["seat_pitch"] > 0.1 * servo["mount_pitch"]
  assert sky["seat_pitch"] < 0.05 * servo["seat_pitch"]


@pytest.mark.parametrize("hz", [2.5, 5.0])
def test_the_suspension_skyhook_isolates_better_than_its_passive_damper(hz):
  heave = (0.02, hz)
  passive = seat_active.rig_run(0.0, seat_active.spring_config(0.0),
                                heave=heave)
  sky = seat_active.rig_run(0.0, seat_active.spring_config(200.0),
                            heave=heave)
  # The passive 0.8 Hz, 0.6-critical spring: the textbook transmissibility.
  w, zeta = hz / 0.8, 0.6
  expected = math.sqrt((1 + (2 * zeta * w) ** 2)
                       / ((1 - w * w) ** 2 + (2 * zeta * w) ** 2))
  assert passive["seat_z"] / passive["mount_z"] == pytest.approx(
      expected, rel=0.1)
  assert sky["seat_z"] < 0.3 * passive["seat_z"]


@pytest.mark.parametrize("skyhook", [200.0, 300.0])
def test_the_skyhook_damps_the_springs_resonance(skyhook):
  sky = seat_active.rig_run(0.0, seat_active.spring_config(skyhook),
                            heave=(0.02, 0.8))
  # A pure skyhook damper of ratio zeta = c / (2 m w) passes 1 / (2 zeta)
  # at the natural frequency (an undamped spring: without bound).
  zeta = skyhook / (2 * 65.0 * 2 * math.pi * 0.8)
  assert sky["seat_z"] / sky["mount_z"] == pytest.approx(1 / (2 * zeta),
                                                         rel=0.15)


def test_a_steady_climb_leaves_the_seat_at_mid_stroke():
  c = seat_active.spring_config(200.0)
  climb = seat_active.rig_run(0.0, c, ramp=0.2, seconds=5.0)  # 0.2 m/s up
  assert abs(climb["stroke_end"]) < 0.002
  c.skyhook_hp_hz = 0.01  # a skyhook on the whole velocity resists the rise
  sags = seat_active.rig_run(0.0, c, ramp=0.2, seconds=5.0)
  assert sags["stroke_end"] < -0.01


def test_the_seat_velocity_is_high_passed():
  c = suspension.default_config()
  dt = 0.005
  v_hp, low = suspension.seat_velocity_step(c, 1.0, 0.0, 0.0, dt, False)
  assert (float(v_hp), float(low)) == (0.0, 0.0)  # the first step
  z, low = 0.0, 0.0
  for _ in range(int(3.0 / dt)):  # 3 s of a steady 0.2 m/s rise
    v_hp, low = suspension.seat_velocity_step(c, z + 0.2 * dt, z, low, dt,
                                              True)
    z += 0.2 * dt
  assert float(v_hp) == pytest.approx(
      0.2 * math.exp(-2 * math.pi * c.skyhook_hp_hz * 3.0), abs=2e-3)
  assert float(low) == pytest.approx(0.2, abs=2e-3)


def test_the_active_force_replaces_the_passive_damper_by_the_skyhook():
  c = suspension.default_config()
  assert suspension.active_force(c, 640.0, 0.3, 0.5, 390.0) == 640.0
  c.skyhook = 300.0
  assert suspension.active_force(c, 640.0, 0.3, 0.5, 390.0) == pytest.approx(
      640.0 + 390.0 * 0.5 - 300.0 * 0.3)


def test_the_tilt_skyhook_target_turns_the_joint_damping_into_a_world_one():
  """The servo's torque kp (target - tilt) - d tilt_rate on the skyhook
  target equals kp (levelled target - tilt) - (d + c) (seat's world rate),
  for either facing (the seat turned for descent)."""
  plant = chair.Plant(arm_qpos=0, arm_dof=0, tilt_dof=0, trunk_pitch_dof=0,
                      trunk_vel_dof=0, seat_body=0, slide_dof=-1, seat_parent=0,
                      horizontal_dirs=np.zeros((3, 0)), tilt_damping=100.0,
                      tilt_kp=10000.0)
  c = chair.default_config()
  c.recline, c.tilt_leveling = 0.35, True
  rng = np.random.default_rng(0)
  for descent in (False, True):
    facing = -1.0 if descent else 1.0
    for _ in range(5):
      carrier, tilt_rate, tilt = rng.uniform(-0.3, 0.3, 3)
      arm = rng.uniform(0.0, 0.3)  # the targets stay inside the joint
      fb = chair.Feedback(arm, carrier, tilt_rate, 0.0, 0.0,
                          np.zeros((3, 0)), np.zeros(3))
      c.tilt_skyhook = 0.0
      level = float(chair.targets(c, 0.1, 0.2, descent, fb, plant)[3])
      c.tilt_skyhook = 700.0
      target = float(chair.targets(c, 0.1, 0.2, descent, fb, plant)[3])
      torque = 10000.0 * (target - tilt) - 100.0 * tilt_rate
      # The seat's world rate in the tilt joint's sense: the joint's rate
      # less the rate that would hold the seat still.
      seat_rate = tilt_rate - (-facing * carrier)
      assert torque == pytest.approx(
          10000.0 * (level - tilt) - (100.0 + 700.0) * seat_rate, abs=1e-2)


@pytest.mark.parametrize("key, value, message", [
    ("tilt_skyhook", -1.0, "chair.tilt_skyhook=-1.0"),
    ("suspension.skyhook", -5.0, "chair.suspension.skyhook=-5.0"),
    ("suspension.skyhook_hp_hz", 0.0, "chair.suspension.skyhook_hp_hz=0.0"),
    ("tilt_skyhook", 500.0, "needs chair.tilt_leveling=True"),
])
def test_bad_active_seat_settings_fail_with_what_to_fix(key, value, message):
  c = chair.default_config()
  c.tilt_leveling = key != "tilt_skyhook" or value < 0
  node = c
  *parents, leaf = key.split(".")
  for p in parents:
    node = node[p]
  node[leaf] = value
  with pytest.raises(ValueError, match=message.replace(".", r"\.")):
    chair.check(c)



def test_the_env_drives_the_active_seat_from_its_measurements():
  """CpuSim's control (the env's own code, jitted): the slide's force and
  the tilt's target, from a chair state set by hand, as the formulas give
  them."""
  from conftest import tiny_config  # pylint: disable=import-outside-toplevel

  import jax  # pylint: disable=import-outside-toplevel
  import mujoco  # pylint: disable=import-outside-toplevel

  from quadchair import cpu_sim  # pylint: disable=import-outside-toplevel

  cfg = tiny_config()
  ch = cfg.env.chair
  ch.recline, ch.tilt_leveling, ch.tilt_skyhook = 0.35, True, 1000.0
  ch.suspension.enabled, ch.suspension.skyhook = True, 200.0
  sim = cpu_sim.CpuSim(cfg.env)
  sim.reset(jax.random.PRNGKey(0), overrides={"mass": 57.0})
  m, d, ids, env = sim.model, sim.data, sim.env.ids, sim.env
  p = env.chair_plant
  d.qvel[p.trunk_pitch_dof], d.qvel[p.arm_dof] = 0.4, -0.1  # rad/s
  d.qvel[p.tilt_dof], d.qvel[p.slide_dof] = 0.05, 0.2  # rad/s, m/s
  mujoco.mj_forward(m, d)
  fb = chair.feedback(d, p)
  dt = cfg.env.tg_dt
  info = {**sim.info, "tg_step": np.int32(3), "seat_z": fb.seat_z - 0.001,
          "seat_v_low": np.float32(0.05)}
  rot = d.xmat[ids.trunk].reshape(3, 3)
  ctrl, updates = sim.controller.control(
      info, d.xpos[ids.trunk], rot, np.zeros(env.action_size), fb)
  v = 0.001 / dt
  low = 0.05 + (1 - math.exp(-2 * math.pi * 0.3 * dt)) * (v - 0.05)
  slide = m.joint(suspension.JOINT)
  sprung = suspension.structure_mass(m, ids.seat_body, ids.passenger) + 57.0
  axis_z = d.xaxis[slide.id][2]  # the arm at 0 after the reset
  force = (sprung * suspension.G * axis_z + m.dof_damping[p.slide_dof] * 0.2
           - 200.0 * (v - low))
  assert float(ctrl[ids.suspension_act]) == pytest.approx(force, rel=1e-3)
  assert float(updates["seat_v_low"]) == pytest.approx(low, rel=1e-4)
  pitch = math.asin(rot[2, 0])  # nose-up
  hold = -(0.4 - 0.1)  # ascent: the tilt turns with the carrier's y
  tilt = (pitch - fb.arm_angle) - 0.35 + (
      100.0 * hold + 1000.0 * (hold - 0.05)) / 10000.0
  assert float(ctrl[ids.chair_act[3]]) == pytest.approx(tilt, abs=1e-5)
