"""Checks that numbers reaching physics or training are finite.

A NaN or an infinity in a config (`--config.env.curriculum.kick_max=nan`)
passes every comparison-free code path and surfaces much later as a
diverged simulation or a NaN loss. `check_finite` walks a whole ConfigDict
(or dict) once and names the first bad field by its dotted key.
"""

import math
import numbers
from typing import Any


def is_number(value: Any) -> bool:
  """True for real numbers (ints, floats, numpy scalars), not for bools."""
  return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_finite(tree, name: str = "") -> None:
  """Raises ValueError at the first non-finite number in `tree`.

  Args:
    tree: a ConfigDict, a dict, a list or tuple, or a number.
    name: dotted key of `tree` itself, for the message (e.g. "env"); the
      error then names, e.g., "env.curriculum.kick_max" or
      "env.lidar.layers_deg[1]".
  """
  if hasattr(tree, "items"):
    for key, value in tree.items():
      check_finite(value, f"{name}.{key}" if name else str(key))
  elif isinstance(tree, (list, tuple)):
    for i, value in enumerate(tree):
      check_finite(value, f"{name}[{i}]")
  elif is_number(tree) and not math.isfinite(tree):
    raise ValueError(f"{name}={tree!r}: must be a finite number")
