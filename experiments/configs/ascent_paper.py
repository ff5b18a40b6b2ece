"""Ascent with the paper's reward only (r_g + r_lv + r_av + r_b + r_fd)."""

from quadchair import config
from quadchair import rewards


def get_config():
  c = config.load_preset("ascent")
  c.name = "ascent_paper"
  c.env.reward = rewards.default_config("paper")
  return c
