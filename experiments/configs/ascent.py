"""Ascent: climb the paper's 10-step, 12 cm staircase with up to 57 kg aboard.

The paper's reward terms plus named shaping (geodesic progress, level seat,
smooth actions, no foot slip, upright trunk with the stair pitch free, a
penalty for touches, and the passenger's comfort: the seat's ISO 2631-1
Wk-weighted vertical acceleration, scale from
experiments/comfort_reward/README.md), and the changes that make the task
learnable from the first exploration, each measured in
experiments/learnability/README.md:

- curriculum: 4 distance levels (1 -> 7 m, 10 -> 57 kg) then 6 kick levels
  of 2 cm, under the population's frontier rule (quadchair/curriculum.py):
  a level is passed once 80 % of its last ~200 episodes, over all envs,
  succeed, and each reset draws its level mostly at the lowest level not
  passed, so the env steps to the full stair do not grow with the env
  count (experiments/scale/);
- the run stops once it passes an exam (quadchair/exam.py): every 2M env
  steps from the curriculum's level 7 (8 cm kicks) on, 128 episodes of the
  mean-action policy at full difficulty, judged as the evaluator judges,
  of which 98 % must succeed (at 128 episodes the lower end of the 95 %
  interval is then ~0.95, the paper's ascent); or once the top level's
  training success holds 0.85 for 5 iterations, which comes much later
  (the top level holds its spread of risers and passengers;
  experiments/scale/README.md has both along four runs);
- the spline TG (the authors' code's alternative to the paper's sine: a
  gentler touch-down) and one shared frequency offset (per-leg noise drifts
  the trot's phases apart);
- the seat reclines while walking, lifting the footrest and the
  passenger's feet over the first treads (20 deg: static clearance at
  12 cm, level trunk, -0.082 m -> +0.061 m; 11.5 deg since the seat rides
  15 cm higher on its spring, experiments/seat_active/README.md), and the
  seat-tilt joint holds that posture against the pitch the arm leaves
  (`chair.tilt_leveling`, experiments/seat_level/README.md) as a skyhook
  (`chair.tilt_skyhook`); the seat rides a levelled spring, 0.8 Hz, +-15
  cm, whose actuator damps the seat's own vertical velocity
  (`chair.suspension`, experiments/seat_suspension/README.md and
  experiments/seat_active/README.md), and a fore-aft spring, 1 Hz, +-12
  cm, whose actuator carries gravity's pull along it
  (experiments/seat_horizontal/README.md);
- training only: a chair, passenger or trunk touch is penalised instead of
  ending the episode (evaluation still counts it as a failure);
- the top level draws its riser from 10-16 cm and its passenger from 10-80
  kg around the full difficulty's 12 cm and 57 kg, so the policy keeps the
  taller risers and the lighter and heavier passengers it is judged on
  (experiments/arrival/README.md: without the spread, the arrival policy
  held 16 cm in 2 of 20 and 10 kg in 16 of 20);
- PPO: a ~6.7 s discount horizon (gamma 0.997 at 50 Hz), rewards scaled to
  goal = +10, fall = -1, entropy 5e-3, initial action std 0.15, clipped
  normalised observations; for thousands of envs (the GPU layout, 8192)
  one unroll of 20 steps per env per update in 8 minibatches (>= 10k
  samples each from 4096 envs up), 5 epochs and brax's adaptive-KL learning
  rate at a KL of 0.02 (legged_gym's layout, its KL target matched to what
  the CPU layout moves per minibatch); on a CPU the 256-env layout of
  quadchair.config.base_config (256 x 8 minibatches, 4 epochs, a fixed
  3e-4) instead.

`ascent_paper` keeps the paper's reward only.
"""

from quadchair import config
from quadchair import rewards


def get_config():
  c = config.base_config("ascent")
  c.name = "ascent"
  env = c.env
  # s, the time limit (the paper: 40). The shipped climbs and descents take
  # ~5 s; at thousands of envs and a ~20M-step budget each env lives only
  # ~100 s, and a stalled episode held for 40 s costs two of its rounds
  # (experiments/scale/README.md). Evaluation keeps the trained limit.
  env.episode_length_s = 20.0
  env.gait.shape = "spline"
  env.gait.frequency_mode = "shared"
  env.chair.recline = 0.2  # rad, seat tilted back while walking
  env.chair.tilt_leveling = True
  env.chair.tilt_skyhook = 1000.0  # N m s/rad
  env.chair.suspension.enabled = True
  env.chair.suspension.natural_hz = 0.8
  # m, down: experiments/seat_stroke/README.md
  env.chair.suspension.stroke = 0.15
  env.chair.suspension.rebound_stroke = 0.20  # m, up
  env.chair.suspension.skyhook = 300.0  # N s/m (descent: 200)
  env.chair.suspension.fore_aft_hz = 1.0
  env.chair.suspension.horizontal_stroke = 0.12  # m
  env.termination.touch = False  # training only: see the reward's touch
  env.reward = rewards.default_config("shaped")
  env.reward.scales.touch = -1000.0  # per second of touching
  env.reward.upright_free_pitch = 0.45  # rad, beyond the flight's 22 deg
  env.reward.scales.comfort = -0.1  # per (m/s^2)^2 s of weighted seat a_z
  cur = env.curriculum
  cur.distance_levels = 4
  cur.kick_levels = 6
  cur.distance_min = 1.0
  cur.mode = "frontier"
  cur.memory = 200  # episodes per level
  cur.min_episodes = 30
  cur.promote_rate = 0.8
  cur.review_share = 0.05
  cur.ahead_share = 0.15
  cur.top_riser_above = 0.04  # m: 10-16 cm at the top level
  cur.top_mass_below = 47.0  # kg: 10-80 kg there
  cur.top_mass_above = 23.0
  c.train.stop_top_success = 0.85
  c.train.stop_iterations = 5
  c.train.exam_every_steps = 2_000_000  # env steps
  c.train.exam_episodes = 128
  c.train.exam_from_frontier = 7
  c.train.stop_exam_success = 0.98
  ppo = c.ppo
  ppo.num_timesteps = 60_000_000  # a cap: the stop rule ends a run sooner
  ppo.num_envs = 8192
  ppo.batch_size = 0  # one unroll per env per update
  ppo.num_minibatches = 8
  ppo.unroll_length = 20
  ppo.num_updates_per_batch = 5
  ppo.learning_rate = 3e-4
  ppo.learning_rate_schedule = "adaptive_kl"
  # The CPU layout that trained the shipped policies moved the policy by a
  # mean KL of 0.022-0.026 per minibatch (experiments/curves/cpu_*); 0.01
  # (legged_gym's) held a 4096-env run to 0.015 at half the CPU's rate.
  ppo.desired_kl = 0.02
  ppo.discounting = 0.997
  ppo.gae_lambda = 0.95
  ppo.reward_scaling = 1e-3
  ppo.entropy_cost = 5e-3
  ppo.init_noise_std = 0.15
  ppo.obs_clip = 5.0
  return c
