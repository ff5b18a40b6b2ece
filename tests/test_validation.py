"""Finite-number checks of configs (issue 16, item 5)."""

import math

import ml_collections
import pytest

from quadchair import config as config_lib
from quadchair import ppo
from quadchair import validation


@pytest.mark.parametrize("name", config_lib.presets())
def test_presets_are_finite_and_in_range(name):
  cfg = config_lib.load_preset(name)
  validation.check_finite(cfg)
  ppo.check_ranges(cfg.ppo)


@pytest.mark.parametrize(
    "value, message",
    [
        ({"a": {"b": math.nan}}, "a.b=nan: must be a finite number"),
        ({"a": (0.0, math.inf)}, "a[1]=inf: must be a finite number"),
        ({"a": [{"b": -math.inf}]}, "a[0].b=-inf"),
    ],
)
def test_check_finite_names_the_dotted_key(value, message):
  with pytest.raises(ValueError, match=message.replace("[", r"\[")):
    validation.check_finite(ml_collections.ConfigDict(value))


def test_check_finite_takes_a_name_and_ignores_non_numbers():
  tree = {"x": "nan", "y": True, "z": None, "w": 3}
  validation.check_finite(tree, "env")  # strings, bools, None: not numbers
  with pytest.raises(ValueError, match=r"^env\.k=nan"):
    validation.check_finite({"k": math.nan}, "env")


def test_is_number():
  assert validation.is_number(2) and validation.is_number(math.nan)
  assert not any(validation.is_number(v) for v in ("1", True, None))
