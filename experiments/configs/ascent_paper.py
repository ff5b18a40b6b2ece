"""Ascent with the paper's reward only (r_g + r_lv + r_av + r_b + r_fd).

Everything else as in `ascent` (curriculum, TG, PPO), except that a touch
ends the episode as in evaluation, since the paper's reward has no touch
penalty to stand in for it.
"""

from quadchair import config
from quadchair import rewards


def get_config():
  c = config.load_preset("ascent")
  c.name = "ascent_paper"
  c.env.reward = rewards.default_config("paper")
  c.env.termination.touch = True
  return c
