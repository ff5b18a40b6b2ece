"""Descent with the paper's reward only (r_g + r_lv + r_av + r_b + r_fd).

As `ascent_paper`: a touch ends the episode, the rest as in `descent`.
"""

from quadchair import config
from quadchair import rewards


def get_config():
  c = config.load_preset("descent")
  c.name = "descent_paper"
  c.env.reward = rewards.default_config("paper")
  c.env.termination.touch = True
  return c
