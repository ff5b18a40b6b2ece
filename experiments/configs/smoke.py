"""Smoke: a few minutes on 2 CPU cores; still learns to walk towards the goal.

Curriculum off, low risers (2 cm), a 2 m goal, a 10 kg passenger, few LiDAR
rays, small networks and few envs: small enough for CI, large enough that the
training return rises measurably.
"""

from quadchair import config
from quadchair import rewards


def get_config():
  c = config.base_config("ascent")
  c.name = "smoke"
  env = c.env
  env.curriculum.enabled = False
  env.curriculum.kick_max = 0.02
  env.curriculum.top_riser_jitter = 0.0
  env.curriculum.distance_max = 2.0
  env.curriculum.mass_max = 10.0
  env.episode_length_s = 8.0
  env.lidar.num_azimuth = 4
  env.lidar.layers_deg = (0.0,)
  env.reward = rewards.default_config("shaped")
  ppo = c.ppo
  ppo.num_timesteps = 40_960
  ppo.num_envs = 16
  ppo.unroll_length = 16
  ppo.batch_size = 32
  ppo.num_minibatches = 4
  ppo.num_updates_per_batch = 4
  ppo.learning_rate = 1e-3
  ppo.policy_hidden_layer_sizes = (64, 64)
  ppo.value_hidden_layer_sizes = (64, 64)
  c.train.checkpoint_every_steps = 20_480
  c.cpu.num_envs = c.cpu.batch_size = c.cpu.num_minibatches = 0  # CPU-sized
  c.cpu.num_updates_per_batch = 0
  c.cpu.learning_rate_schedule = ""
  return c
