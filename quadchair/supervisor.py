"""The trip's safety supervisor: rules that stop the chair before harm.

Stair-climbing wheelchairs never change mode on a flight and stop when the
device or the seat leaves its rated attitude (Scewo's manual; ISO 7176-28;
anchors.md, "Arriving and stopping"). The trip asks the supervisor:

  `may_transform`: a wheel<->walk transformation only with all four toes
    over ground of one level (the floor or the landing), never on a flight;
  `check_climb`: after each decision of the gait, the trunk's roll and
    pitch and, on the flight, the seat's pitch from its set posture against
    BOUNDS; outside them the trip stops the gait (the legs hold their last
    targets) instead of walking on towards a fall.

The first rule that acts is reported (`Verdict`: rule, measured value,
bound, phase), so a failed trip says which rule stopped it and why.
"""

import dataclasses
import math

import numpy as np

LEVEL_TOLERANCE = 0.01  # m: toes over ground this close share a level


@dataclasses.dataclass(frozen=True)
class Bound:
  """One safe-attitude rule: |value| must stay at or below `limit_deg`."""

  name: str
  limit_deg: float
  source: str


BOUNDS = (
    # The steepest stair ISO 7176-28 tests stair-climbing devices on; the
    # paper's flight is 22 deg, so 35 deg of trunk pitch is no stair's.
    Bound("trunk_pitch", 35.0, "ISO 7176-28: stairs tested up to 35 deg"),
    # ISO 7176-23/-24 ask for >= 7 deg of static stability margin sideways;
    # the shipped climbs roll the trunk (and seat) up to ~10 deg (model
    # cards' seat roll peaks), so beyond 10 + 7 deg that margin is gone.
    Bound("trunk_roll", 17.0,
          "ISO 7176-23/-24: 7 deg lateral margin beyond the ~10 deg of"
          " normal climbs"),
    # The seat's pitch from its set posture on the flight: the cards'
    # target is 5 deg and their worst episode 3.5; three times the target
    # is a passenger tipping, not a climb.
    Bound("seat_pitch_from_set", 15.0,
          "3 x the 5 deg seat-level target on the flight (issue 18)"),
)


@dataclasses.dataclass(frozen=True)
class Verdict:
  """A rule that acted: what it measured against which bound, and where."""

  rule: str
  value: float  # deg (attitude rules) or m (level spread)
  bound: float
  phase: str
  source: str

  def message(self) -> str:
    unit = "m" if self.rule == "no_mode_change_on_flight" else "deg"
    return (f"supervisor: {self.rule} {self.value:.2f} {unit} beyond"
            f" {self.bound:g} {unit} in {self.phase} ({self.source})")


def level_spread(ground_z) -> float:
  """Spread (m) of the ground heights under the four toes."""
  z = np.asarray(ground_z, float)
  return float(z.max() - z.min())


def may_transform(ground_z, phase: str) -> Verdict | None:
  """None if the toes stand on one level; else the flight rule's verdict."""
  spread = level_spread(ground_z)
  if spread <= LEVEL_TOLERANCE:
    return None
  return Verdict("no_mode_change_on_flight", spread, LEVEL_TOLERANCE, phase,
                 "toes over different stair levels: never change mode on a"
                 " flight")


def attitude(trunk_pitch, trunk_roll, seat_from_set, on_flight: bool):
  """The measured values (deg) of BOUNDS, the seat's only on the flight."""
  return {"trunk_pitch": math.degrees(abs(trunk_pitch)),
          "trunk_roll": math.degrees(abs(trunk_roll)),
          "seat_pitch_from_set": (math.degrees(abs(seat_from_set))
                                  if on_flight else 0.0)}


def check_climb(values: dict, phase: str) -> Verdict | None:
  """The first bound that `values` (from `attitude`) leaves, else None."""
  for b in BOUNDS:
    if values[b.name] > b.limit_deg:
      return Verdict(b.name, values[b.name], b.limit_deg, phase, b.source)
  return None
