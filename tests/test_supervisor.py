"""The trip's safety supervisor (issue 29): its rules on given readings."""

import math

from quadchair import supervisor


def test_no_mode_change_with_toes_on_different_levels():
  assert supervisor.may_transform([0.36, 0.36, 0.36, 0.355], "to_wheel") is None
  v = supervisor.may_transform([1.2, 1.2, 1.08, 1.08], "to_wheel")
  assert v.rule == "no_mode_change_on_flight" and v.phase == "to_wheel"
  assert abs(v.value - 0.12) < 1e-9
  assert "never change mode on a flight" in v.message()
  assert "\n" not in v.message()


def test_the_first_bound_left_is_reported():
  calm = supervisor.attitude(math.radians(22), math.radians(5),
                             math.radians(2), on_flight=True)
  assert supervisor.check_climb(calm, "climb") is None
  rolled = supervisor.attitude(math.radians(22), math.radians(20),
                               math.radians(2), on_flight=True)
  v = supervisor.check_climb(rolled, "climb")
  assert v.rule == "trunk_roll" and abs(v.value - 20) < 1e-9
  assert v.bound == 17.0 and "ISO 7176" in v.message()
  # The seat's pitch from its set posture counts on the flight only (the
  # seat reclines from level at the start, 11.5 deg, on the floor).
  off = supervisor.attitude(0.0, 0.0, math.radians(20), on_flight=False)
  assert supervisor.check_climb(off, "climb") is None
  on = supervisor.attitude(0.0, 0.0, math.radians(20), on_flight=True)
  assert supervisor.check_climb(on, "climb").rule == "seat_pitch_from_set"


def test_every_bound_states_its_source():
  assert {b.name for b in supervisor.BOUNDS} == {
      "trunk_pitch", "trunk_roll", "seat_pitch_from_set"}
  assert all(b.source and b.limit_deg > 0 for b in supervisor.BOUNDS)
