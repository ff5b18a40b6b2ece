"""The staircases a training run draws from, one per episode (issue 30).

A mix names staircases of `stairs.SCENES` with weights (`env.mix`). Every
reset draws one inside the jitted step, on either physics backend. The
curriculum moves through its geometry as well as its riser: the level's
difficulty q (its riser over the curriculum's full riser, `kick_max`)
scales the drawn staircase's riser, and eases its tread and width in from
the env's own staircase (`env.stairs`, the longest tread and widest flight
of the mix), so the lowest levels are the same low, wide corridor for every
entry and the top level is the named staircase itself (and the top level's
riser spread, scaled likewise, up to `max_riser`).

One MJX model holds every entry. Straight flights of the env's
staircase's length slide its boxes per episode (mocap bodies,
`stairs.Box.tread_shift`): a step box as long as the longest tread, its
front at the step's nosing, lies hidden under the next step wherever the
tread is shorter, so the boxes' union is the shorter flight exactly
(tests/test_stair_mix.py); the walls move in for a narrower flight. So a
mix of straight flights adds no geom and no collision pair. A turning
staircase (l_shaped, spiral) is a layout of its own (`Entries.layouts`,
quadchair.stair_shapes): its boxes are laid into the model's box slots per
episode, turned and sized; its riser scales with the level like the
others', its tread and width stay its own.
"""

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jp
import ml_collections
import numpy as np

from quadchair import stairs

# StairSpec fields every straight entry shares with the env's staircase:
# the length of the flight, its floor and landing, its walls.
SHARED = ("kind", "num_steps", "floor_length", "landing_length",
          "wall_height", "wall_thickness")
TURNING = ("l_shaped", "spiral")  # kinds that are layouts of their own


def default_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  # Named staircases (stairs.SCENES) drawn per episode; empty: the env's
  # staircase alone, as before mixes existed.
  c.stairs = ()
  c.weights = ()  # one per entry, any positive scale; empty: equal
  c.max_riser = 0.22  # m, the tallest riser a scaled spread may reach
  return c


@dataclasses.dataclass(frozen=True)
class Entries:
  """A mix as arrays: probabilities and full-difficulty geometry (m)."""

  names: tuple[str, ...]
  probs: np.ndarray
  riser: np.ndarray
  tread: np.ndarray
  width: np.ndarray
  base_tread: float  # the env's staircase's, the longest of the mix
  base_width: float
  kick_max: float  # the curriculum's full riser: difficulty 1
  max_riser: float
  # Per entry its layout: 0 the env's staircase (slid), k > 0 the turning
  # geometry layouts[k - 1] (turning entries alike but for the riser share
  # one).
  shape: np.ndarray = dataclasses.field(
      default_factory=lambda: np.zeros(0, np.int32))
  layouts: tuple[stairs.StairSpec, ...] = ()


class Draw(NamedTuple):
  """One episode's staircase: its entry and geometry (m)."""

  kind: jax.Array  # int32 index into Entries.names
  riser: jax.Array
  tread: jax.Array
  width: jax.Array


def active(c) -> bool:
  """Whether `c` (an env.mix config) mixes staircases at all."""
  return len(tuple(c.stairs)) > 0


def entries(c, base: stairs.StairSpec, kick_max: float) -> Entries:
  """The mix `c` over the env's staircase `base`; a mix that one model
  cannot hold is refused in one line (stairs.StairError) naming what to
  change."""
  names = tuple(c.stairs)
  if len(set(names)) < len(names):
    raise stairs.StairError(
        f"env.mix.stairs={names} names a staircase twice: weight it"
        " instead (env.mix.weights)")
  weights = tuple(c.weights) or (1.0,) * len(names)
  if len(weights) != len(names):
    raise stairs.StairError(
        f"env.mix.weights has {len(weights)} values for {len(names)}"
        " staircases: give one per staircase, or none for equal weights")
  if min(weights) < 0 or sum(weights) <= 0:
    raise stairs.StairError(
        f"env.mix.weights={weights}: use non-negative weights with a"
        " positive sum")
  specs = []
  for name in names:
    try:
      spec = stairs.scene_spec(name)
    except (KeyError, ValueError) as e:
      raise stairs.StairError(f"env.mix.stairs: {e}") from None
    if spec.kind in TURNING:
      specs.append(spec)
      continue
    for field in SHARED:
      if getattr(spec, field) != getattr(base, field):
        raise stairs.StairError(
            f"env.mix.stairs: {name!r} has {field}={getattr(spec, field)!r}"
            f" where env.stairs has {getattr(base, field)!r}: a straight"
            " entry of a mix is a flight of the env's staircase's length")
    if spec.tread > base.tread or spec.width > base.width:
      raise stairs.StairError(
          f"env.mix.stairs: {name!r} (tread {spec.tread} m, width"
          f" {spec.width} m) exceeds env.stairs (tread {base.tread} m, width"
          f" {base.width} m): give env.stairs the mix's longest tread and"
          " widest flight")
    specs.append(spec)
  if max(s.riser for s in specs) > c.max_riser:
    raise stairs.StairError(
        f"env.mix.max_riser={c.max_riser} m is below a staircase's riser:"
        f" raise it to at least {max(s.riser for s in specs)} m")
  w = np.asarray(weights, float)
  layouts, shape = _layouts(specs)
  turning = shape > 0  # their tread and width are their layouts' own
  return Entries(
      names=names,
      probs=w / w.sum(),
      riser=np.array([s.riser for s in specs]),
      tread=np.where(turning, base.tread, [s.tread for s in specs]),
      width=np.where(turning, base.width, [s.width for s in specs]),
      base_tread=base.tread,
      base_width=base.width,
      kick_max=kick_max,
      max_riser=c.max_riser,
      shape=shape,
      layouts=layouts,
  )


def _layouts(specs):
  """(distinct turning geometries, each spec's layout index: 0 straight)."""
  layouts, shape = [], []
  for spec in specs:
    if spec.kind not in TURNING:
      shape.append(0)
      continue
    geometry = spec.replace(riser=0.0)
    if geometry not in layouts:
      layouts.append(geometry)
    shape.append(layouts.index(geometry) + 1)
  return tuple(layouts), np.array(shape, np.int32)


def has_turning(e: Entries | None) -> bool:
  """Whether a mix lays turning staircases into the box slots."""
  return e is not None and len(e.layouts) > 0


def max_riser(e: Entries, curriculum_riser: float) -> float:
  """The tallest riser (m) the mix draws under a curriculum whose tallest
  is `curriculum_riser`."""
  q = curriculum_riser / e.kick_max
  return float(min(np.max(e.riser) * q, e.max_riser))


def draw_kind(e: Entries, rng) -> jax.Array:
  """An episode's entry of the mix, drawn by its weight (int32)."""
  return jax.random.choice(rng, len(e.names),
                           p=jp.asarray(e.probs)).astype(jp.int32)


def draw(e: Entries, riser, rng, kind=None) -> Draw:
  """An episode's staircase at the curriculum's `riser` (m, the level's
  difficulty; `curriculum.sample_scene`): entry `kind`, or one drawn."""
  kind = draw_kind(e, rng) if kind is None else jp.asarray(kind, jp.int32)
  q = riser / e.kick_max
  ease = jp.clip(q, 0.0, 1.0)
  tread = e.base_tread + (jp.asarray(e.tread)[kind] - e.base_tread) * ease
  width = e.base_width + (jp.asarray(e.width)[kind] - e.base_width) * ease
  return Draw(
      kind=kind.astype(jp.int32),
      riser=jp.minimum(jp.asarray(e.riser)[kind] * q, e.max_riser),
      tread=tread,
      width=width,
  )

