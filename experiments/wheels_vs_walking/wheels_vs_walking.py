"""Wheels vs walking on flat ground with a 57 kg passenger (issue 8).

  python experiments/wheels_vs_walking/wheels_vs_walking.py [--mass 57]
      [--json out.json]

Both modes in C MuJoCo on the trip scene with riser 0 (a plain floor; the
stair boxes are moved below it), the same MJCF, servos and recorder as
quadchair.trip:

  wheels   the wheeled posture, wheeled.SwerveDrive commanded 1.0 m/s
           forward from rest (slewed at 1 m/s^2).
  walking  the env's walking stance and its open-loop TG: the stair env's
           control loop with a zero policy action and the env's default
           config (quadchair.env.default_config("ascent")), i.e. the 1.5 Hz
           trot with a 0.2 m swing, ramped in over the first 0.5 s.

Energy: the integral of sum |tau qdot| over the 28 actuated joints (12
walking joints, 4 thigh-yaw steering joints, 4 wheels, 8 chair joints), tau
= actuator force + the servo damping the MJCF models as joint damping; the
integral of the positive part only (no regeneration credited), the part
dissipated in the servo damping (b qdot^2) and the split by joint group are
reported too. Energy per metre divides by the trunk's
path length in the plane. Comfort: the passenger pelvis accelerometer,
vertical world component with gravity removed: RMS and the frequency of
the largest spectral peak in 1-20 Hz (Hann window); and at the seat as
ISO 2631-1:1997 measures it (quadchair.comfort): the seat accelerometer in
the seat's axes, gravity removed, weighted Wd (x, y) and Wk (z) over the
whole recording (the 0.4 Hz band-limiting filter needs seconds to settle),
then a_w per axis, the vector sums, MTVV, VDV and crest factor over the
window, and the Annex C band of the comfort vector sum.

Windows (the same length, WINDOW_S): walking from the end of the gait ramp;
wheels at steady cruise after TRACK_S. A third row, wheels from rest over
the distance the walking window covered, includes the acceleration.
The open-loop TG does not keep a 57 kg passenger up for long: the script
reports when the trunk first tilts past FALL_TILT and refuses a walking
window that overlaps it.
"""

import argparse
import json
import math

import numpy as np

from quadchair import env as env_lib
from quadchair import trip
from quadchair import wheeled

WINDOW_S = 2.0  # s, measurement window in both modes
RAMP_S = 0.5  # s, the env's gait ramp (walking starts measuring here)
TRACK_S = 2.5  # s, wheels: cruise window starts here
WHEELS_S = 6.0  # s of driving recorded
WALK_MAX_S = 6.0  # s of walking recorded at most
FALL_TILT = math.radians(20.0)  # rad, trunk tilt that marks the fall
FMIN = 1.0  # Hz, lowest frequency searched (a 2 s window resolves 0.5 Hz)
FMAX = 20.0  # Hz
PAD = 8  # zero padding of the spectrum (interpolates the peak's position)
CORRIDOR_WIDTH = 6.0  # m: the open-loop TG turns; keep the walls away


def _trip(mass: float, task="ascent") -> trip.Trip:
  spec = trip.trip_spec(riser=0.0, floor_length=12.0, landing_length=12.0,
                        width=CORRIDOR_WIDTH)
  cfg = trip.TripConfig(task=task, spec=spec, mass=mass, fps=0)
  env_cfg = env_lib.default_config(task)
  return trip.Trip(cfg, policy=None, env_cfg=env_cfg)


def peak_hz(signal, dt: float):
  """Frequency (Hz) of the largest peak in [FMIN, FMAX]; None if flat."""
  x = np.asarray(signal, float)
  if np.std(x) < 1e-3:
    return None
  x = (x - x.mean()) * np.hanning(len(x))
  n = PAD * len(x)
  spec = np.abs(np.fft.rfft(x, n))
  freq = np.fft.rfftfreq(n, dt)
  band = (freq >= FMIN) & (freq <= FMAX)
  return float(freq[band][np.argmax(spec[band])])


def _record_damping(t: trip.Trip):
  """Adds the servo damping's power (b qdot^2, W) to every recorded step."""
  rec, d = t.rec, t.data
  dof = t.model.jnt_dofadr[t.model.actuator_trnid[:, 0]]
  step = rec.step

  def wrapped():
    step()
    rec.samples[rec.phase].setdefault("damping", []).append(
        float(-np.sum(d.qfrc_damper[dof] * d.qvel[dof])))

  rec.step = wrapped


def _window(samples: dict, start: int, stop: int, dt: float) -> dict:
  cut = {k: v[start:stop] for k, v in samples.items()}
  out = trip.summarize(cut, dt)
  out["energy_damping_J"] = float(np.sum(cut["damping"]) * dt)
  out["passenger_acc_z_freq_hz"] = peak_hz(cut["acc_z"], dt)
  out["seat_acc_z_rms_unweighted"] = float(
      np.sqrt(np.mean(np.square(np.asarray(cut["seat_acc"])[:, 2]))))
  out["speed_m_s"] = out["distance_m"] / out["duration_s"]
  xy = np.asarray(cut["xy"])
  out["net_displacement_m"] = float(np.linalg.norm(xy[-1] - xy[0]))
  out["window_s"] = [start * dt, stop * dt]
  return out


def wheels(mass: float) -> tuple[dict, dict]:
  """(cruise window, from-rest samples) on wheels at 1.0 m/s."""
  t = _trip(mass)
  t.reset()
  _record_damping(t)
  t.rec.begin("wheels")
  drive = wheeled.SwerveDrive(t.geom)
  dt = t.rec.dt
  for _ in range(int(round(WHEELS_S / dt))):
    steer, speed = drive.step(np.array([trip.CRUISE, 0.0, 0.0]), dt)
    wheeled.drive_targets(t.data, t.ids, t.geom, steer, speed)
    t.step()
  t.rec.weigh()
  samples = t.rec.samples["wheels"]
  a = int(round(TRACK_S / dt))
  t.close()
  return _window(samples, a, a + int(round(WINDOW_S / dt)), dt), samples


def walking(mass: float) -> tuple[dict, dict]:
  """(window after the ramp, fall info) of the open-loop TG walking."""
  t = _trip(mass)
  t.place_walking(t.course.walk_start_x)
  _record_damping(t)
  t.rec.begin("walking")
  climber = trip.Climber(t.env)
  import jax  # pylint: disable=import-outside-toplevel

  climber.begin(t.rec, jax.random.PRNGKey(0), 0.0, t.goal_index, mass)
  zero = np.zeros(t.env.action_size, np.float32)
  dt = t.rec.dt
  fall_s, env_done_s, why = None, None, None
  per_decision = int(round(t.env.config.ctrl_dt / dt))
  yaw = []
  for k in range(int(round(WALK_MAX_S / t.env.config.ctrl_dt))):
    _, out, _ = climber.step(t.rec, zero)
    now = (k + 1) * per_decision * dt
    rot = t.data.xmat[t.ids.trunk].reshape(3, 3)
    yaw.append(math.atan2(rot[1, 0], rot[0, 0]))
    if env_done_s is None and bool(out["done"]):
      env_done_s = now
      why = [k for k in ("success", "fell", "touched", "timeout")
             if bool(out[k])]
    if fall_s is None and float(out["tilt"]) > FALL_TILT:
      fall_s = now
      break
  t.rec.weigh()
  samples = t.rec.samples["walking"]
  t.close()
  a = int(round(RAMP_S / dt))
  b = a + int(round(WINDOW_S / dt))
  if fall_s is not None and b * dt > fall_s:
    raise RuntimeError(
        f"the TG fell at {fall_s:.2f} s, inside the walking window"
        f" [{a * dt:.1f}, {b * dt:.1f}] s: shorten WINDOW_S")
  yaw = np.unwrap(yaw)
  ka, kb = a // per_decision, b // per_decision - 1
  info = {"env_episode_end_s": env_done_s, "env_episode_end": why,
          "tilt_past_20deg_s": fall_s,
          "yaw_change_in_window_deg": math.degrees(yaw[kb] - yaw[ka]),
          "recorded_s": len(samples["power"]) * dt}
  return _window(samples, a, b, dt), info


def _distance_matched(samples: dict, distance: float, dt: float) -> dict:
  xy = np.asarray(samples["xy"])
  path = np.concatenate([[0.0], np.cumsum(
      np.linalg.norm(np.diff(xy, axis=0), axis=-1))])
  stop = int(np.searchsorted(path, distance)) + 1
  return _window(samples, 0, stop, dt)


def _row(name, r):
  f = r["passenger_acc_z_freq_hz"]
  g = r["energy_by_group_J"]
  return (f"| {name} | {r['window_s'][0]:.2f}-{r['window_s'][1]:.2f} |"
          f" {r['distance_m']:.2f} ({r['net_displacement_m']:.2f}) |"
          f" {r['speed_m_s']:.2f} |"
          f" {r['energy_J']:.0f} | {r['energy_positive_J']:.0f} |"
          f" {r['energy_damping_J']:.0f} |"
          f" {r['energy_per_m_J']:.1f} |"
          f" {g['legs']:.0f} / {g['steering']:.0f} / {g['wheels']:.0f} /"
          f" {g['chair']:.0f} | {r['passenger_acc_z_rms']:.3f} |"
          f" {'-' if f is None else f'{f:.2f}'} |")


def _comfort_row(name, r):
  return (f"| {name} | {r['seat_acc_z_rms_unweighted']:.3f} |"
          f" {r['seat_aw_x']:.3f} / {r['seat_aw_y']:.3f} /"
          f" {r['seat_aw_z']:.3f} | {r['seat_av']:.3f} |"
          f" {r['seat_av_health']:.3f} | {r['seat_mtvv_z']:.3f} |"
          f" {r['seat_vdv_z']:.3f} | {r['seat_crest_z']:.1f} |"
          f" {r['seat_band']} |"
          f" {r['seat_pitch_peak_deg']:.1f} / {r['seat_pitch_rms_deg']:.1f} |"
          f" {r['seat_roll_peak_deg']:.1f} / {r['seat_roll_rms_deg']:.1f} |")


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--mass", type=float, default=57.0, help="passenger (kg)")
  p.add_argument("--json", help="also write the numbers here")
  args = p.parse_args(argv)
  cruise, from_rest = wheels(args.mass)
  walk, fall = walking(args.mass)
  dt = 0.005
  matched = _distance_matched(from_rest, walk["distance_m"], dt)
  rows = {"wheels_cruise": cruise, "wheels_from_rest": matched,
          "walking_tg": walk}
  print(f"passenger {args.mass:g} kg; walking: {json.dumps(fall)}")
  print("| mode | window (s) | path (net) (m) | speed (m/s) | |tau qdot| (J)"
        " | positive (J) | damping (J) | J/m |"
        " legs / steer / wheels / chair (J) |"
        " acc_z RMS (m/s^2) | acc_z peak (Hz) |")
  print("|---|---|---|---|---|---|---|---|---|---|---|")
  for name, r in rows.items():
    print(_row(name, r))
  print()
  print("| mode | seat z RMS, unweighted (m/s^2) |"
        " seat a_w x / y / z (m/s^2) | a_v (m/s^2) |"
        " a_v health (m/s^2) | MTVV z (m/s^2) | VDV z (m/s^1.75) |"
        " crest z | Annex C band (a_v) | seat pitch peak / RMS (deg) |"
        " seat roll peak / RMS (deg) |")
  print("|---|---|---|---|---|---|---|---|---|---|---|")
  for name, r in rows.items():
    print(_comfort_row(name, r))
  ratio = walk["energy_per_m_J"] / cruise["energy_per_m_J"]
  print(f"walking / wheels (cruise) energy per metre: {ratio:.0f}x")
  if args.json:
    with open(args.json, "w", encoding="utf-8") as f:
      json.dump({"mass_kg": args.mass, "walking_fall": fall, **rows}, f,
                indent=1)


if __name__ == "__main__":
  main()
