"""experiments/seat_lift/seat_lift_bound.py's ideal lift is the filter it
says."""

import math

from conftest import load_experiment
import numpy as np
import pytest
from scipy import signal

bound = load_experiment("seat_lift/seat_lift_bound")
FS = 200.0  # Hz, the physics rate the evaluator records at


@pytest.mark.parametrize("freq, gain", [
    (3.8, 3 * (0.5 / 3.8) ** 2),  # the 1/f^2 fall above the corner
    (0.02, 1.0),  # the slow climb passes
])
def test_the_seat_follows_h_of_its_mount(freq, gain):
  seat, _ = bound.lift_filters(0.5, FS)
  t = np.arange(0.0, 200.0 / freq, 1.0 / FS)
  y = signal.sosfilt(seat, np.sin(2 * math.pi * freq * t))
  tail = y[len(y) // 2:]  # past the start's transient
  assert np.max(np.abs(tail)) == pytest.approx(gain, rel=0.03)


def test_a_steady_climb_costs_no_stroke():
  _, stroke = bound.lift_filters(0.5, FS)
  acc = np.zeros(int(30 * FS))
  acc[200] = 0.25 * FS  # the mount starts climbing at 0.25 m/s
  s = signal.sosfilt(stroke, acc)
  w = 2 * math.pi * 0.5
  # The stroke is v (t - w t^2 / 2) e^{-w t}: largest at w t = 2 - sqrt 2.
  peak = 0.25 / w * (math.sqrt(2) - 1) * math.exp(math.sqrt(2) - 2)
  assert np.max(np.abs(s)) == pytest.approx(peak, rel=0.02)
  assert abs(s[-1]) < 1e-6  # back to mid stroke while still climbing


def test_bound_reports_before_and_after():
  t = np.arange(0.0, 10.0, 1.0 / FS)
  acc = 5.0 * np.sin(2 * math.pi * 3.8 * t)
  out = bound.bound(acc, FS, [0.5])
  assert out["aw_z_lift0.5"] < 0.1 * out["aw_z"]
  # The sine's own displacement (8.8 mm) plus the climb its start implies:
  # from rest, the mount's mean velocity is A / w_g (0.21 m/s).
  w_g, w = 2 * math.pi * 3.8, 2 * math.pi * 0.5
  climb = 5.0 / w_g / w * (math.sqrt(2) - 1) * math.exp(math.sqrt(2) - 2)
  assert out["stroke_peak_m_lift0.5"] == pytest.approx(
      5.0 / w_g ** 2 + climb, rel=0.1)
