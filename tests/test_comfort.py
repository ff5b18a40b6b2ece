"""ISO 2631-1:1997 comfort at the seat (issue 18): weightings, measures, probe.

Table 3 below is ISO 2631-1:1997, Table 3 (principal frequency weightings
in one-third octaves, factor x 1000), Wk and Wd from 0.1 to 80 Hz. The
standard itself is not in this repository: the 0.5-80 Hz entries are as
several independent public transcriptions give them, 0.1-0.4 Hz as one
does, and every entry but one lies within its 3-digit rounding of the
standard's own Annex A definition (`comfort.response`). The exception is
Wd at 10 Hz: the table prints 212, Annex A gives 201.8 (0.43 dB lower);
the transcriptions agree on 212, so it is the table's, not a copying slip.

Tolerances: the analog weighting against the table, 0.05 dB (rounding to
3 significant digits is at most 0.5 in 100, 0.043 dB); the digital
weighting at the simulator's 200 Hz against the table, 0.1 dB (rounding,
plus the measured 0.012 dB of design error and the sine fit); Wd at 10 Hz,
0.5 dB for the table's 0.43 dB.
"""

import math

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest
from scipy import signal

from quadchair import comfort
from quadchair import trip
from quadchair import wheeled

FREQ = (0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8, 1.0, 1.25,
        1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0,
        25.0, 31.5, 40.0, 50.0, 63.0, 80.0)  # Hz
TABLE_3 = {  # factor x 1000 at FREQ
    "Wk": (31.2, 48.6, 79.0, 121, 182, 263, 352, 418, 459, 477, 482, 484,
           494, 531, 631, 804, 967, 1039, 1054, 1036, 988, 902, 768, 636,
           513, 405, 314, 246, 186, 132),
    "Wd": (62.4, 97.3, 158, 243, 365, 530, 713, 853, 944, 992, 1011, 1008,
           968, 890, 776, 642, 512, 409, 323, 253, 212, 161, 125, 100, 80.0,
           63.2, 49.4, 38.8, 29.5, 21.1),
}
ROUNDING_DB = 0.05
DIGITAL_DB = 0.1
TABLE_QUIRK = ("Wd", 10.0)  # printed 212, Annex A 201.8
QUIRK_DB = 0.5
SIM_RATE = 200.0  # Hz, the env's physics (sim_dt 0.005 s)


def _table(kind):
  return np.array(FREQ), np.array(TABLE_3[kind]) / 1000.0


def _tolerance(kind, f, tol):
  return QUIRK_DB if (kind, f) == TABLE_QUIRK else tol


def _sine_gain(fn, f, fs):
  """Amplitude gain of `fn` on a sine at f Hz, fitted after settling."""
  t = np.arange(int(max(20.0, 40.0 / f) * fs)) / fs
  y = fn(np.sin(2 * math.pi * f * t))
  half = len(t) // 2
  basis = np.stack([np.sin(2 * math.pi * f * t[half:]),
                    np.cos(2 * math.pi * f * t[half:])], axis=1)
  coef = np.linalg.lstsq(basis, y[half:], rcond=None)[0]
  return float(np.hypot(*coef))


def _db(a, b):
  return 20 * np.log10(np.asarray(a) / np.asarray(b))


@pytest.mark.parametrize("kind", ["Wk", "Wd"])
def test_annex_a_weighting_is_table_3(kind):
  f, table = _table(kind)
  err = _db(comfort.response(kind, f), table)
  for fi, e in zip(f, err):
    assert abs(e) <= _tolerance(kind, fi, ROUNDING_DB), (kind, fi, e)
  print(kind, "Annex A vs Table 3, max dB:", np.max(np.abs(err)))


@pytest.mark.parametrize("kind", ["Wk", "Wd"])
def test_digital_weighting_at_the_sim_rate_is_table_3(kind):
  """Over the band (0.5-80 Hz), sines at 200 Hz through `weight`."""
  f, table = _table(kind)
  band = f >= comfort.BAND_HZ[0]
  gains = [_sine_gain(lambda x: comfort.weight(x, SIM_RATE, kind), fi,
                      SIM_RATE) for fi in f[band]]
  err = _db(gains, table[band])
  for fi, e in zip(f[band], err):
    assert abs(e) <= _tolerance(kind, fi, DIGITAL_DB), (kind, fi, e)
  design = _db(gains, comfort.response(kind, f[band]))
  assert np.max(np.abs(design)) < 0.02
  print(kind, "200 Hz vs Table 3, max dB:", np.max(np.abs(err)),
        "vs Annex A:", np.max(np.abs(design)))


def test_bad_input_raises_one_clear_error():
  x = np.zeros(1000)
  with pytest.raises(comfort.ComfortError, match="at least 200 Hz"):
    comfort.weight(x, 100.0, "Wk")
  with pytest.raises(comfort.ComfortError, match="at least 2 s"):
    comfort.weight(np.zeros(300), SIM_RATE, "Wk")
  x[5] = np.nan
  with pytest.raises(comfort.ComfortError, match="non-finite"):
    comfort.weight(x, SIM_RATE, "Wd")
  with pytest.raises(comfort.ComfortError, match="unknown weighting"):
    comfort.weight(np.zeros(1000), SIM_RATE, "Wz")
  with pytest.raises(comfort.ComfortError, match=r"\(n, 3\)"):
    comfort.seat_weighted(np.zeros((1000, 2)), SIM_RATE)
  with pytest.raises(comfort.ComfortError, match="comfort band"):
    comfort.comfort_band(math.nan)
  with pytest.raises(comfort.ComfortError, match="50 Hz"):
    comfort.stream_sos(0.05)
  assert issubclass(comfort.ComfortError, ValueError)


def test_measures_of_steady_sines():
  """a_w, vector sums, crest, VDV and MTVV of 4 Hz (z) and 1 Hz (x)."""
  fs, dur = SIM_RATE, 30.0
  t = np.arange(int(dur * fs)) / fs
  acc = np.zeros((len(t), 3))
  acc[:, 2] = 2.0 * np.sin(2 * math.pi * 4.0 * t)  # m/s^2
  acc[:, 0] = 0.5 * np.sin(2 * math.pi * 1.0 * t)
  aw, running = comfort.seat_weighted(acc, fs)
  steady = slice(int(5 * fs), None)  # past the filters' settling
  s = comfort.summary(aw[steady], running[steady], fs)
  wz, wx = comfort.response("Wk", 4.0), comfort.response("Wd", 1.0)
  assert s["aw_z"] == pytest.approx(2.0 * wz / math.sqrt(2), rel=1e-3)
  assert s["aw_x"] == pytest.approx(0.5 * wx / math.sqrt(2), rel=1e-3)
  assert s["aw_y"] == 0.0
  assert s["av"] == pytest.approx(math.hypot(s["aw_x"], s["aw_z"]))
  assert s["av_health"] == pytest.approx(
      math.hypot(1.4 * s["aw_x"], s["aw_z"]))
  assert s["crest_z"] == pytest.approx(math.sqrt(2), rel=1e-2)
  assert math.isnan(s["crest_y"])  # 0 / 0: no signal on y
  # VDV of a sine of amplitude A over T: A (3 T / 8)^(1/4).
  span = (len(t) - int(5 * fs)) / fs
  assert s["vdv_z"] == pytest.approx(
      2.0 * wz * (3 * span / 8)**0.25, rel=1e-3)
  assert s["mtvv_z"] == pytest.approx(s["aw_z"], rel=1e-2)
  assert s["band"] == comfort.comfort_band(s["av"])
  assert list(s) == list(comfort.SUMMARY_KEYS)


def test_running_rms_mtvv_and_crest_see_a_shock():
  fs = SIM_RATE
  aw = np.zeros(int(10 * fs))
  aw[int(5 * fs):int(5.2 * fs)] = 3.0  # 0.2 s at 3 m/s^2
  run = comfort.running_rms(aw, fs)
  assert run.max() == pytest.approx(3.0 * math.sqrt(0.2), rel=1e-6)
  assert run[int(5.2 * fs) - 1] == pytest.approx(run.max())
  assert run[int(6.3 * fs)] == 0.0  # the 1 s window has passed it
  assert comfort.rms(aw) == pytest.approx(3.0 * math.sqrt(0.02))
  assert comfort.crest_factor(aw) == pytest.approx(math.sqrt(50))
  assert comfort.vdv(aw, fs) == pytest.approx((81 * 0.2)**0.25)
  # Linear running r.m.s. of a constant: a ramp over the first second.
  ones = comfort.running_rms(np.ones(int(3 * fs)), fs)
  assert ones[int(0.25 * fs) - 1] == pytest.approx(0.5)
  assert np.allclose(ones[int(fs):], 1.0)


@pytest.mark.parametrize("a_v, words", [
    (0.1, "not uncomfortable"),
    (0.315, "a little uncomfortable"),
    (0.55, "a little uncomfortable / fairly uncomfortable"),
    (0.7, "fairly uncomfortable"),
    (0.9, "fairly uncomfortable / uncomfortable"),
    (1.3, "uncomfortable / very uncomfortable"),
    (2.0, "very uncomfortable"),
    (2.2, "very uncomfortable / extremely uncomfortable"),
    (12.0, "extremely uncomfortable"),
])
def test_comfort_bands_in_annex_c_words(a_v, words):
  assert comfort.comfort_band(a_v) == words


def test_tilt_peak_and_rms():
  pitch = np.radians([0.0, 3.0, -4.0, 3.0])
  out = comfort.tilt(np.zeros(4), pitch)
  assert out["pitch_peak_deg"] == pytest.approx(4.0)
  assert out["pitch_rms_deg"] == pytest.approx(math.sqrt(34 / 4))
  assert out["roll_peak_deg"] == 0.0


def test_streaming_wk_matches_the_weighting_below_nyquist():
  """The 50 Hz biquads against Wk, and the JAX step against scipy."""
  dt = 0.02
  sos = comfort.stream_sos(dt)
  f = np.geomspace(0.5, 24.99, 400)
  _, h = signal.sosfreqz(sos, worN=f, fs=1 / dt)
  err = np.abs(_db(np.abs(h), comfort.response("Wk", f)))
  for top, tol in ((10.0, 0.2), (16.0, 0.4), (25.0, 0.75)):
    assert err[f <= top].max() <= tol, (top, err[f <= top].max())
  print("streaming Wk at 50 Hz, max dB to 10/16/25 Hz:",
        [float(err[f <= top].max()) for top in (10.0, 16.0, 25.0)])
  x = np.random.default_rng(0).normal(0.0, 3.0, 500).astype(np.float32)

  @jax.jit
  def run(xs):
    return jax.lax.scan(lambda s, a: comfort.wk_filter_step(s, a, dt),
                        comfort.wk_filter_init(), xs)[1]

  y = np.asarray(run(jp.asarray(x)))
  assert y.dtype == np.float32
  np.testing.assert_allclose(y, signal.sosfilt(sos, x), atol=1e-4)


def test_seat_probe_reads_the_seat_gravity_free():
  """The `seat_acc` accelerometer, in the seat's axes, gravity removed.

  The Trip builds the stair env (mjx.put_model validates the new sensor).
  Parked on wheels the seat reads ~0 (the raw sensor ~ +g up the seat's
  z); accelerating forward at the drive's slew the seat's x reads the
  trunk's acceleration.
  """
  t = trip.Trip(trip.TripConfig(fps=0))
  t.reset()
  m, d = t.model, t.data
  probe = comfort.SeatProbe(m)
  mujoco.mj_step(m, d)
  sensor = m.sensor(comfort.SEAT_ACC_SENSOR)
  raw = d.sensordata[m.sensor_adr[sensor.id]:][:3]
  rot = d.site_xmat[m.sensor_objid[sensor.id]].reshape(3, 3)
  assert np.allclose(raw, rot.T @ [0, 0, 9.81], atol=0.05)
  assert np.linalg.norm(probe.acceleration(d)) < 0.05
  drive = wheeled.SwerveDrive(t.geom)
  acc, vx = [], []
  for _ in range(int(round(0.8 / m.opt.timestep))):
    steer, speed = drive.step(np.array([trip.CRUISE, 0.0, 0.0]),
                              m.opt.timestep)
    wheeled.drive_targets(d, t.ids, t.geom, steer, speed)
    mujoco.mj_step(m, d)
    acc.append(probe.acceleration(d))
    vx.append(d.qvel[0])
  t.close()
  acc = np.array(acc)[40:]  # past the first 0.2 s
  trunk = np.gradient(vx, m.opt.timestep)[40:]
  assert np.mean(acc[:, 0]) == pytest.approx(np.mean(trunk), rel=0.1)
  assert np.mean(acc[:, 0]) > 0.5
  assert abs(np.mean(acc[:, 2])) < 0.1
