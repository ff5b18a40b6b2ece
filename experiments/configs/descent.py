"""Descent: walk backwards down the paper's staircase with up to 57 kg aboard.

The ascent preset (same reward, curriculum, network and PPO settings) with
the task flipped: start on the landing, goal on the floor, seat turned to
face the travel direction; the seat's skyhook gentler.
"""

from quadchair import config


def get_config():
  c = config.load_preset("ascent")
  c.name = "descent"
  c.env.task = "descent"
  # N s/m: 300 holds the seat up into its stops as the trunk drops a tall
  # riser, and loses descents there (experiments/seat_stroke/README.md).
  c.env.chair.suspension.skyhook = 200.0
  return c
