"""Ascent over a mix of straight staircases, one drawn per episode (issue 30).

The ascent preset with `env.mix`: the paper's flight (10 x 12 cm on 30 cm
treads, 2 m wide) in 40 % of the episodes, and in 20 % each the steep
flights commercial stair-climbers are rated for (18 cm on 28 cm, 20 cm on
25 cm) and a 1.2 m wide one. The curriculum scales each one's riser with
its level and eases its tread and width in from the paper's, so its top
level is the named staircases themselves (quadchair/stair_mix.py). One
model holds them all: the env slides the same boxes per episode.
"""

from quadchair import config


def get_config():
  c = config.load_preset("ascent")
  c.name = "ascent_stairs"
  c.env.mix.stairs = ("straight", "steep_18", "steep_20", "narrow")
  c.env.mix.weights = (0.4, 0.2, 0.2, 0.2)
  # The exam plays the paper's flight only, which a mix run can already do
  # (experiments/stairs/): the top level's training success ends it instead.
  c.train.exam_every_steps = 0
  c.train.stop_exam_success = 0.0
  return c
