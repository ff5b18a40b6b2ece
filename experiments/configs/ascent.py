"""Ascent: climb the paper's 10-step, 12 cm staircase with up to 57 kg aboard.

The paper's reward terms plus the named shaping terms of the "shaped" preset
(geodesic progress, level seat, smooth actions, no foot slip, upright trunk);
`--config.env.reward=...` cannot swap presets, so a paper-only run sets the
shaping scales to 0 or uses experiments/configs/ascent_paper.py.
"""

from quadchair import config
from quadchair import rewards


def get_config():
  c = config.base_config("ascent")
  c.name = "ascent"
  c.env.reward = rewards.default_config("shaped")
  ppo = c.ppo
  ppo.num_timesteps = 150_000_000
  ppo.num_envs = 8192
  ppo.batch_size = 1024
  ppo.num_minibatches = 16
  ppo.unroll_length = 20
  ppo.num_updates_per_batch = 4
  ppo.init_noise_std = 0.25  # gentler first exploration of the 121 kg robot
  return c
