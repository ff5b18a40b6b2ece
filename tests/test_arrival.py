"""Arrival (issue 29): success means standing in the goal; the TG fades."""

import math

import jax.numpy as jp
import numpy as np
import pytest

from quadchair import arrival
from quadchair import env as env_lib
from quadchair import evaluate
from quadchair import rewards


def test_fade_runs_from_slow_to_stop_radius():
  c = arrival.default_config()
  d = jp.array([0.0, c.stop_radius, (c.stop_radius + c.slow_radius) / 2,
                c.slow_radius, 5.0])
  np.testing.assert_allclose(arrival.fade(c, d), [0, 0, 0.5, 1, 1],
                             atol=1e-6)
  c.slow_radius = 0.0  # no fade
  np.testing.assert_allclose(arrival.fade(c, d), 1.0)


def test_centre_distance_is_continuous_at_the_region_edge():
  centre, half = jp.array([5.0, 0.0]), jp.array([0.5, 0.5])
  # Along the approach: the geodesic distance to the region (0 inside) is
  # 4.5 - x outside; the centre distance is then 5 - x on both sides.
  for x in (3.0, 4.49, 4.5, 4.51, 4.8, 5.0):
    geodesic = max(4.5 - x, 0.0)
    d = arrival.centre_distance(geodesic, jp.array([x, 0.0]), centre, half)
    assert float(d) == pytest.approx(abs(5.0 - x), abs=1e-6)


def test_hold_counts_standing_decisions_in_a_row():
  c = arrival.default_config()
  need = arrival.hold_steps(c, 0.02)
  assert need == 50
  held = jp.int32(0)
  for _ in range(need - 1):
    held = arrival.update_hold(c, held, jp.array(True), jp.array(0.05))
  assert not bool(arrival.arrived(c, held, jp.array(True), 0.02))
  assert bool(arrival.arrived(
      c, arrival.update_hold(c, held, True, 0.05), True, 0.02))
  # Too fast, or outside the region: the count starts again.
  assert int(arrival.update_hold(c, held, True, 0.2)) == 0
  assert int(arrival.update_hold(c, held, False, 0.0)) == 0
  c.hold_s = 0.0  # the paper's rule: success on entry, at any speed
  assert bool(arrival.arrived(c, jp.int32(0), jp.array(True), 0.02))


@pytest.mark.parametrize("key,value,words", [
    ("stop_speed", 0.0, "threshold > 0"),
    ("stop_speed", -0.1, "threshold > 0"),
    ("hold_s", -1.0, "hold_s=-1.0"),
    ("hold_s", 40.0, "episode_length_s"),
    ("stop_radius", 3.0, "stop_radius < slow_radius"),
])
def test_impossible_arrival_is_refused_in_one_line(key, value, words):
  c = env_lib.default_config("ascent")
  c.arrival[key] = value
  with pytest.raises(ValueError, match=words) as e:
    env_lib.check_config(c)
  assert "\n" not in str(e.value)


def test_speed_reward_asks_to_stand_only_where_the_tg_fades():
  c = rewards.default_config("paper")
  nav, zero = jp.array([1.0, 0.0]), jp.zeros(3)

  def lin_vel(v, scale):
    return float(rewards.paper_terms(
        c, jp.array([v, 0.0, 0.0]), zero, nav, 0.0, False, False,
        speed_scale=scale)["lin_vel"])

  assert lin_vel(2.0, 1.0) == 1.0  # the paper's term far from the goal
  assert lin_vel(0.0, 0.0) == 1.0  # standing where the TG has stopped
  assert lin_vel(1.0, 0.0) == pytest.approx(math.exp(-2.0 * 1.0))
  assert lin_vel(1.0, 0.5) == pytest.approx(math.exp(-2.0 * 0.5 * 0.7**2))
  assert lin_vel(0.3, 0.5) == pytest.approx(1.0)  # at the faded target


def test_arrival_stats_of_an_episode():
  dt = 0.02
  speed = np.array([1.0, 2.0, 1.5, 0.5, 0.1, 0.1, 0.1])
  approach = np.array([3.0, 0.9, 0.2, 0.0, 0.0, 0.0, 0.0])
  in_goal = approach == 0.0
  flight = np.array([True, True, False, False, False, False, False])
  row = evaluate.arrival_stats(speed, approach, in_goal, flight, True, dt)
  assert row["reached"] and row["stopped"]
  assert row["peak_speed_last_metre"] == 2.0
  assert row["peak_speed_flight"] == 2.0
  assert row["time_to_stop_s"] == pytest.approx(4 * dt)
  never = evaluate.arrival_stats(speed, approach + 1, in_goal & False,
                                 flight & False, False, dt)
  assert not never["reached"] and not never["stopped"]
  assert math.isnan(never["peak_speed_flight"])
  assert math.isnan(never["time_to_stop_s"])
