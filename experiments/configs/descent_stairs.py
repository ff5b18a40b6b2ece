"""Descent over a mix of straight staircases, one drawn per episode.

The descent preset with the ascent_stairs preset's mix (quadchair/
stair_mix.py): the paper's flight in 40 % of the episodes, 18 cm on 28 cm,
20 cm on 25 cm and a 1.2 m wide flight in 20 % each.
"""

from quadchair import config


def get_config():
  c = config.load_preset("descent")
  c.name = "descent_stairs"
  mix = config.load_preset("ascent_stairs").env.mix
  c.env.mix.stairs = tuple(mix.stairs)
  c.env.mix.weights = tuple(mix.weights)
  # The exam plays the paper's flight only, which a mix run can already do
  # (experiments/stairs/): the top level's training success ends it instead.
  c.train.exam_every_steps = 0
  c.train.stop_exam_success = 0.0
  return c
