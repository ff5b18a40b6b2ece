"""Descent: walk backwards down the paper's staircase with up to 57 kg aboard.

The ascent preset (same reward, curriculum, network and PPO settings) with
the task flipped: start on the landing, goal on the floor, seat turned to
face the travel direction.
"""

from quadchair import config


def get_config():
  c = config.load_preset("ascent")
  c.name = "descent"
  c.env.task = "descent"
  return c
