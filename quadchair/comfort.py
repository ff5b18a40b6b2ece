"""Passenger comfort at the seat, measured as ISO 2631-1:1997 measures it.

The seat surface's acceleration in the seat's basicentric axes (x forward,
y left, z up; clause 5.2, Figure 1), with gravity removed, is weighted with
Wd (x, y) and Wk (z) (Table 1), and summarised as the standard does: the
weighted r.m.s. a_w per axis (6.1), the crest factor (6.2.1), the 1 s
running r.m.s. and its maximum MTVV (6.3.1), the fourth-power vibration dose
value VDV (6.3.2), the vector sums (6.5) with the comfort k factors (8.2)
and the health ones (7.2), and the comfort band of the comfort vector sum
in Annex C's words.

Offline weighting (`weight`): each analog section of Annex A (band-limiting
high- and low-pass, acceleration-velocity transition, upward step) is
discretised by the bilinear transform, prewarped at its own corner
frequency, at a working rate of at least WORK_RATE_HZ, and the signal is
band-limited-interpolated up to that rate (scipy.signal.resample_poly)
before `sosfilt` and taken back to its own rate after. Why: the simulator
samples at 200 Hz, where a bilinear design at the signal's own rate is
18 dB low at 80 Hz (the frequency axis is squeezed onto Nyquist); at
3200 Hz the prewarped sections are within 0.012 dB of the analog weighting
over 0.5-80 Hz. The signal needs a rate of at least MIN_RATE_HZ (80 Hz, the
top of the band, at 0.8 of Nyquist) and MIN_DURATION_S of record.

Streaming weighting (`wk_filter_init` / `wk_filter_step`): pure JAX, a fixed
biquad cascade designed at the caller's rate (e.g. the env's 50 Hz decisions)
for use inside a jitted env; see `stream_sos` for its match to Wk.
"""

import dataclasses
import functools
import math

import jax.numpy as jp
import numpy as np
from scipy import signal

TAU_S = 1.0  # s, running r.m.s. integration time for MTVV (6.3.1)
BAND_HZ = (0.5, 80.0)  # Hz, health, comfort and perception (clause 1)
# 80 Hz at no more than 0.8 of Nyquist: the interpolation passes it.
MIN_RATE_HZ = BAND_HZ[1] / 0.4  # Hz, 200
# One period of the band's lowest frequency; the 0.4 Hz band-limiting
# high-pass has settled to 1 % of a step by then (Wk; Wd in 3 s).
MIN_DURATION_S = 1.0 / BAND_HZ[0]  # s, 2
WORK_RATE_HZ = 3200.0  # Hz, the offline weighting's bilinear rate
STREAM_MIN_RATE_HZ = 50.0  # Hz: f4 of Wk (12.5 Hz) at half of Nyquist
# Vector-sum multiplying factors, seated, seat surface x, y, z.
K_COMFORT = (1.0, 1.0, 1.0)  # clause 8.2 (comfort)
K_HEALTH = (1.4, 1.4, 1.0)  # clause 7.2 (health)
# Annex C (C.2.3): overall vibration total value (m/s^2) -> likely
# reaction. The ranges overlap in the standard; all that match are given.
BANDS = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, math.inf, "extremely uncomfortable"),
)
# `summary`'s keys, in order.
SUMMARY_KEYS = ("aw_x", "aw_y", "aw_z", "av", "av_health", "mtvv_x",
                "mtvv_y", "mtvv_z", "vdv_x", "vdv_y", "vdv_z", "crest_x",
                "crest_y", "crest_z", "band")
SEAT_ACC_SENSOR = "seat_acc"  # MJCF accelerometer at the `seat` site
Q_BUTTERWORTH = 1.0 / math.sqrt(2.0)  # Q1 = Q2 of the band limiting
_TWO_PI = 2.0 * math.pi


class ComfortError(ValueError):
  """A signal the weightings cannot assess; the message says why."""


@dataclasses.dataclass(frozen=True)
class Weighting:
  """Annex A parameters (Hz) of one frequency weighting; K = 1."""

  f3: float  # a-v transition zero
  f4: float  # a-v transition pole pair
  q4: float
  f5: float | None = None  # upward step zeros (None: no step)
  q5: float | None = None
  f6: float | None = None  # upward step poles
  q6: float | None = None
  f1: float = 0.4  # band limiting high-pass (all weightings)
  f2: float = 100.0  # band limiting low-pass


WEIGHTINGS = {
    "Wk": Weighting(f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35,
                    q6=0.91),
    "Wd": Weighting(f3=2.0, f4=2.0, q4=0.63),
}
SEAT_AXES = ("Wd", "Wd", "Wk")  # x, y, z on the seat surface (Table 1)


# --------------------------------------------------------------------------
# The weightings
# --------------------------------------------------------------------------


def _weighting(kind: str) -> Weighting:
  if kind not in WEIGHTINGS:
    raise ComfortError(f"unknown weighting {kind!r}: use Wk or Wd")
  return WEIGHTINGS[kind]


def analog_sections(kind: str) -> dict:
  """Annex A's transfer functions, {name: ((b, a), f_warp)}.

  b, a: numerator and denominator polynomials in s, highest power first;
  f_warp: the frequency (Hz) the section is prewarped at (its corner).
  """
  w = _weighting(kind)
  w1, w2, w3, w4 = (_TWO_PI * f for f in (w.f1, w.f2, w.f3, w.f4))
  q = Q_BUTTERWORTH
  out = {
      "high_pass": (([1.0, 0.0, 0.0], [1.0, w1 / q, w1 * w1]), w.f1),
      "low_pass": (([w2 * w2], [1.0, w2 / q, w2 * w2]), w.f2),
      "transition": (([w4 * w4 / w3, w4 * w4],
                      [1.0, w4 / w.q4, w4 * w4]), w.f4),
  }
  if w.f5 is not None:
    w5, w6 = _TWO_PI * w.f5, _TWO_PI * w.f6
    out["step"] = (([1.0, w5 / w.q5, w5 * w5], [1.0, w6 / w.q6, w6 * w6]),
                   math.sqrt(w.f5 * w.f6))
  return out


def response(kind: str, freq_hz) -> np.ndarray:
  """|H| of the analog weighting at `freq_hz` (the exact weighting)."""
  s = 1j * _TWO_PI * np.asarray(freq_hz, float)
  h = np.ones_like(s)
  for (b, a), _ in analog_sections(kind).values():
    h = h * np.polyval(b, s) / np.polyval(a, s)
  return np.abs(h)


def _sos_row(b, a) -> np.ndarray:
  b = np.concatenate([np.zeros(3 - len(b)), b])
  return np.concatenate([b / a[0], a / a[0]])


@functools.lru_cache(maxsize=16)
def digital_sos(kind: str, fs: float) -> np.ndarray:
  """Second-order sections of `kind` at `fs` (Hz): prewarped bilinear."""
  rows = []
  for (b, a), f_warp in analog_sections(kind).values():
    # Frequency scaling s -> s / c maps the digital f_warp onto the analog.
    c = math.tan(math.pi * f_warp / fs) * fs / (math.pi * f_warp)
    b = np.asarray(b) / c ** np.arange(len(b) - 1, -1, -1)
    a = np.asarray(a) / c ** np.arange(len(a) - 1, -1, -1)
    rows.append(_sos_row(*signal.bilinear(b, a, fs)))
  return np.array(rows)


def check_rate(fs: float) -> None:
  """ComfortError unless `fs` (Hz) resolves the weightings' band."""
  if not fs >= MIN_RATE_HZ * (1 - 1e-9):
    raise ComfortError(
        f"sampled at {fs:g} Hz: the weightings' band reaches"
        f" {BAND_HZ[1]:g} Hz (ISO 2631-1 clause 1) and needs at least"
        f" {MIN_RATE_HZ:g} Hz")


def check_signal(x, fs: float) -> np.ndarray:
  """`x` as a float array with time on axis 0, or ComfortError."""
  check_rate(fs)
  x = np.asarray(x, float)
  if x.ndim == 0 or len(x) < MIN_DURATION_S * fs - 1e-6:
    n = 0 if x.ndim == 0 else len(x)
    raise ComfortError(
        f"{n} samples ({n / fs:.2f} s) at {fs:g} Hz: the weightings need at"
        f" least {MIN_DURATION_S:g} s (one period of {BAND_HZ[0]:g} Hz)")
  if not np.all(np.isfinite(x)):
    raise ComfortError("the signal has non-finite samples")
  return x


def weight(x, fs: float, kind: str) -> np.ndarray:
  """Frequency-weighted acceleration (m/s^2) of `x` sampled at `fs` Hz.

  Args:
    x: acceleration (m/s^2), time on axis 0 (any further axes are channels).
    fs: sample rate (Hz), at least MIN_RATE_HZ.
    kind: "Wk" or "Wd".

  Returns:
    The weighted signal, same shape and rate (the standard's causal filter).
  """
  x = check_signal(x, fs)
  up = max(1, math.ceil(WORK_RATE_HZ / fs - 1e-9))
  xu = signal.resample_poly(x, up, 1, axis=0) if up > 1 else x
  y = signal.sosfilt(digital_sos(kind, fs * up), xu, axis=0)
  return y[::up]


# --------------------------------------------------------------------------
# Measures (clause 6)
# --------------------------------------------------------------------------


def rms(aw) -> np.ndarray:
  """r.m.s. over time (axis 0), eq. (1) of 6.1."""
  return np.sqrt(np.mean(np.square(aw), axis=0))


def running_rms(aw, fs: float, tau: float = TAU_S) -> np.ndarray:
  """Linear running r.m.s. (6.3.1, eq. 2): the last `tau` s; zero before."""
  sq = np.cumsum(np.square(np.asarray(aw, float)), axis=0)
  n = max(1, int(round(tau * fs)))
  past = np.concatenate([np.zeros((n,) + sq.shape[1:]), sq[:-n]])
  return np.sqrt(np.maximum(sq - past, 0.0) / n)


def vdv(aw, fs: float) -> np.ndarray:
  """Fourth-power vibration dose value (m/s^1.75), eq. (4) of 6.3.2."""
  return (np.sum(np.asarray(aw, float)**4, axis=0) / fs)**0.25


def crest_factor(aw) -> np.ndarray:
  """Peak over r.m.s. of the weighted signal (6.2.1)."""
  peak = np.max(np.abs(aw), axis=0)
  r = rms(aw)
  return np.where(r > 0, peak / np.where(r > 0, r, 1.0), np.nan)


def vector_sum(aw_xyz, k=K_COMFORT) -> float:
  """Vibration total value sqrt(sum (k a_w)^2) (6.5)."""
  return float(np.sqrt(np.sum((np.asarray(k) * np.asarray(aw_xyz))**2)))


def _in_band(a_v: float, lo: float, hi: float) -> bool:
  if lo == 0:
    return a_v < hi  # "less than"
  if math.isinf(hi):
    return a_v > lo  # "greater than"
  return lo <= a_v <= hi


def comfort_band(a_v: float) -> str:
  """Annex C's likely reaction to `a_v` (m/s^2); overlaps joined by ' / '."""
  if not (math.isfinite(a_v) and a_v >= 0):
    raise ComfortError(f"no comfort band for {a_v!r} m/s^2")
  return " / ".join(name for lo, hi, name in BANDS if _in_band(a_v, lo, hi))


def tilt(roll, pitch) -> dict:
  """Seat roll and pitch (rad in) peak and r.m.s. (deg out)."""
  out = {}
  for name, v in (("pitch", pitch), ("roll", roll)):
    deg = np.degrees(np.asarray(v, float))
    out[f"{name}_peak_deg"] = float(np.max(np.abs(deg)))
    out[f"{name}_rms_deg"] = float(np.sqrt(np.mean(deg**2)))
  return out


# --------------------------------------------------------------------------
# The seat
# --------------------------------------------------------------------------


def seat_weighted(acc, fs: float) -> tuple[np.ndarray, np.ndarray]:
  """(weighted (n, 3), 1 s running r.m.s. (n, 3)) of seat x, y, z (m/s^2)."""
  acc = np.asarray(acc, float)
  if acc.ndim != 2 or acc.shape[1] != 3:
    raise ComfortError(f"seat acceleration must be (n, 3), not {acc.shape}")
  aw = np.stack([weight(acc[:, i], fs, kind)
                 for i, kind in enumerate(SEAT_AXES)], axis=1)
  return aw, running_rms(aw, fs)


def summary(aw, running, fs: float) -> dict:
  """ISO 2631-1 measures of a stretch of a weighted seat record.

  Args:
    aw: (n, 3) weighted seat acceleration x, y, z (m/s^2), a slice of
      `seat_weighted`'s first output: the filters ran over the whole record.
    running: (n, 3) the matching slice of its running r.m.s.
    fs: sample rate (Hz).

  Returns:
    aw_{x,y,z} (m/s^2), av (comfort vector sum) and av_health, mtvv_{x,y,z}
    (m/s^2), vdv_{x,y,z} (m/s^1.75), crest_{x,y,z} and band (Annex C, of
    av).
  """
  aw = np.asarray(aw, float)
  if not len(aw):
    raise ComfortError("an empty stretch has no comfort measures")
  a = rms(aw)
  out = {f"aw_{ax}": float(v) for ax, v in zip("xyz", a)}
  out["av"] = vector_sum(a, K_COMFORT)
  out["av_health"] = vector_sum(a, K_HEALTH)
  for name, v in (("mtvv", np.max(running, axis=0)), ("vdv", vdv(aw, fs)),
                  ("crest", crest_factor(aw))):
    out.update({f"{name}_{ax}": float(x) for ax, x in zip("xyz", v)})
  out["band"] = comfort_band(out["av"])
  return out


def assess(acc, fs: float) -> dict:
  """`summary` of a whole seat record (n, 3) of acceleration (m/s^2)."""
  return summary(*seat_weighted(acc, fs), fs)


class SeatProbe:
  """The seat surface's acceleration from a C MuJoCo model's sensors."""

  def __init__(self, model):
    sensor = model.sensor(SEAT_ACC_SENSOR)
    self._adr = int(model.sensor_adr[sensor.id])
    self._site = int(model.sensor_objid[sensor.id])
    self._gravity = np.array(model.opt.gravity)

  def acceleration(self, data) -> np.ndarray:
    """(3,) m/s^2 in the seat's axes, gravity removed.

    The accelerometer reads R^T (a - g) (a specific force); adding R^T g
    leaves the seat's own acceleration R^T a, the vibration of 5.2.
    """
    rot = data.site_xmat[self._site].reshape(3, 3)
    read = data.sensordata[self._adr:self._adr + 3]
    return read + rot.T @ self._gravity


# --------------------------------------------------------------------------
# Streaming Wk in JAX
# --------------------------------------------------------------------------


def _matched_z(b, a, fs: float, f_gain: float) -> np.ndarray:
  """Biquad with poles and zeros at exp(s / fs); |H| matched at f_gain."""
  bd = np.real(np.poly(np.exp(np.roots(b) / fs)))
  ad = np.real(np.poly(np.exp(np.roots(a) / fs)))
  z = np.exp(2j * math.pi * f_gain / fs)
  s = 2j * math.pi * f_gain
  gain = abs(np.polyval(b, s) / np.polyval(a, s)) / abs(
      np.polyval(bd, z) / np.polyval(ad, z))
  return _sos_row(gain * bd, ad)


def _magnitude_matched(b, a, fs: float, freqs, target) -> np.ndarray:
  """Biquad with poles at exp(s / fs) whose |H| equals `target` at `freqs`.

  |B(e^jw)|^2 = c0 + c1 cos w + c2 cos 2w is solved for at three
  frequencies, then factored into its minimum-phase numerator.
  """
  ad = np.real(np.poly(np.exp(np.roots(a) / fs)))
  w = 2 * math.pi * np.asarray(freqs) / fs
  den2 = np.abs(np.polyval(ad, np.exp(1j * w)))**2
  c0, c1, c2 = np.linalg.solve(
      np.stack([np.ones_like(w), np.cos(w), np.cos(2 * w)], axis=1),
      np.asarray(target)**2 * den2)
  roots = np.roots([c2 / 2, c1 / 2, c0, c1 / 2, c2 / 2])
  inside = roots[np.argsort(np.abs(roots))][:len(roots) // 2]
  bd = np.real(np.poly(inside))
  ref = np.exp(1j * w[0])
  gain = np.asarray(target)[0] * abs(np.polyval(ad, ref)) / abs(
      np.polyval(bd, ref))
  return _sos_row(gain * bd, ad)


@functools.lru_cache(maxsize=16)
def stream_sos(dt: float) -> np.ndarray:
  """Wk as three biquads at 1 / dt Hz for step-by-step filtering.

  High-pass and upward step: matched z (poles and zeros at exp(s dt)),
  gain matched at Nyquist. The a-v transition, whose 12.5 Hz corner lies
  near Nyquist at control rates: poles at exp(s dt), numerator matched in
  magnitude at 0 Hz, 12.5 Hz and Nyquist to the transition times the
  band-limiting low-pass (dropped as a section: >= 0.998 below 25 Hz).
  At dt = 0.02 s (50 Hz) the cascade is within 0.17 dB of Wk over
  0.5-10 Hz, 0.35 dB to 16 Hz and 0.69 dB to Nyquist (tests/test_comfort.py
  measures it); content above Nyquist is not seen at all.
  """
  fs = 1.0 / dt
  if fs < STREAM_MIN_RATE_HZ * (1 - 1e-9):
    raise ComfortError(
        f"dt = {dt:g} s: the streaming Wk needs at least"
        f" {STREAM_MIN_RATE_HZ:g} Hz (dt <= {1 / STREAM_MIN_RATE_HZ:g} s)")
  secs = analog_sections("Wk")
  nyq = fs / 2
  (bl, al), _ = secs["low_pass"]
  (bt, at), f4 = secs["transition"]
  freqs = np.array([0.0, f4, nyq])
  s = 2j * math.pi * freqs
  target = np.abs(np.polyval(bt, s) / np.polyval(at, s)
                  * np.polyval(bl, s) / np.polyval(al, s))
  return np.array([
      _matched_z(*[np.asarray(v) for v in secs["high_pass"][0]], fs, nyq),
      _magnitude_matched(bt, at, fs, freqs, target),
      _matched_z(*[np.asarray(v) for v in secs["step"][0]], fs, nyq),
  ])


def wk_filter_init():
  """Zero state of the streaming Wk: (3 sections, 2) float32."""
  return jp.zeros((3, 2), jp.float32)


def wk_filter_step(state, accel_z, dt: float):
  """One sample through the streaming Wk (transposed direct form II).

  Args:
    state: (3, 2) from `wk_filter_init` or the previous step.
    accel_z: seat vertical acceleration (m/s^2, gravity removed), a scalar.
    dt: sample period (s), a Python float (the coefficients are constants).

  Returns:
    (new state, Wk-weighted acceleration in m/s^2).
  """
  sos = jp.asarray(stream_sos(float(dt)), state.dtype)
  x = jp.asarray(accel_z, state.dtype)
  rows = []
  for i in range(sos.shape[0]):
    b0, b1, b2, _, a1, a2 = sos[i]
    y = b0 * x + state[i, 0]
    rows.append(jp.stack([b1 * x - a1 * y + state[i, 1], b2 * x - a2 * y]))
    x = y
  return jp.stack(rows), x
