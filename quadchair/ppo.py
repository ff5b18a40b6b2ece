"""PPO on brax's own pieces (networks, loss, GAE, normaliser), resumable.

brax's `ppo.train` checkpoints only the networks and the normaliser: a resume
restarts Adam and the step count (brax#655). This loop uses the same brax
building blocks (`ppo_networks`, `ppo_losses.compute_ppo_loss`,
`gradients.loss_and_pgrad`, `running_statistics`) but keeps the whole
training state in one pytree -- parameters, optimiser state, normaliser,
iteration count, the environments' state and the random key -- so a run
saved at iteration k and resumed continues exactly as if never stopped.

All local devices are used through `jax.pmap` (envs split evenly); the key
schedule depends only on the seed and the iteration, so seeds are honoured.
"""

import functools
from typing import Any, Callable, NamedTuple

from brax.training import gradients
from brax.training import types
from brax.training.acme import running_statistics
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks
import flax
import jax
import jax.numpy as jp
import ml_collections
import numpy as np
import optax

from quadchair import compat
from quadchair import curriculum

AXIS = "i"


def default_config() -> ml_collections.ConfigDict:
  """PPO hyperparameters (Playground's locomotion defaults, tuned here)."""
  c = ml_collections.ConfigDict()
  c.num_timesteps = 100_000_000
  c.num_envs = 4096
  c.unroll_length = 20
  # Unrolls per minibatch; 0 = num_envs / num_minibatches: every env one
  # unroll per update, the layout for thousands of envs.
  c.batch_size = 256
  c.num_minibatches = 32
  c.num_updates_per_batch = 4
  c.discounting = 0.99
  c.gae_lambda = 0.95
  c.learning_rate = 3e-4  # the initial one under "adaptive_kl"
  # "fixed", or "adaptive_kl" (brax's and rsl_rl's: after each minibatch the
  # rate is divided by 1.5 where the policy's KL from the rollout's exceeds
  # 2 x desired_kl and multiplied by 1.5 where it is below half of it).
  c.learning_rate_schedule = "fixed"
  c.desired_kl = 0.01
  c.min_learning_rate = 1e-5
  c.max_learning_rate = 1e-2
  c.entropy_cost = 1e-3
  c.clipping_epsilon = 0.2
  c.max_grad_norm = 1.0  # per network: policy and value are clipped apart
  c.reward_scaling = 1e-2
  c.normalize_observations = True
  # |normalised observation| cap; 0 = none. brax's running statistics never
  # clip, and a feature that was constant for a long time (the riser during
  # the curriculum's flat phase) would otherwise enter at ~1e3 std.
  c.obs_clip = 0.0
  # Initial std of the Gaussian policy (actions are clipped to [-1, 1]).
  # brax's tanh-normal starts at softplus(0) = 0.69 before the tanh, which
  # kicks the 121 kg robot over within 0.3 s through 0.1 m foot residuals;
  # a state-independent, learned log-std starting lower explores gently.
  c.init_noise_std = 0.35
  c.policy_hidden_layer_sizes = (512, 256, 128)
  c.value_hidden_layer_sizes = (512, 256, 128)
  c.seed = 0
  c.max_devices = 0  # 0 = all local devices
  # Each env's first episode ends at a time limit drawn from (0, full]
  # (legged_gym's init_at_random_ep_len), so the population does not reach
  # each phase of its episodes in step (experiments/scale/).
  c.stagger_start = False
  return c


SCHEDULES = ("fixed", "adaptive_kl")


def batch_size(c) -> int:
  """Unrolls per minibatch (`c.batch_size`, or derived from the env count
  where it is 0)."""
  return c.batch_size or c.num_envs // max(c.num_minibatches, 1)


def steps_per_iteration(c) -> int:
  return batch_size(c) * c.num_minibatches * c.unroll_length


def check_layout(c, device_count: int) -> None:
  """One-line errors for batch layouts that brax's PPO cannot use."""
  if c.num_envs <= 0 or c.batch_size < 0 or c.num_minibatches <= 0:
    raise ValueError("ppo.num_envs and num_minibatches must be > 0, and"
                     " batch_size >= 0 (0 = num_envs / num_minibatches)")
  if not c.batch_size and (c.num_envs % c.num_minibatches
                           or c.num_minibatches > c.num_envs):
    raise ValueError(
        f"ppo.batch_size=0 splits the ppo.num_envs={c.num_envs} envs into"
        f" ppo.num_minibatches={c.num_minibatches}: use a divisor of"
        f" {c.num_envs}, or set batch_size")
  c = _explicit(c)
  if c.num_envs % device_count:
    raise ValueError(
        f"ppo.num_envs={c.num_envs} is not divisible by the {device_count}"
        f" devices: use a multiple of {device_count}"
    )
  if (c.batch_size * c.num_minibatches) % c.num_envs:
    rollout = c.batch_size * c.num_minibatches
    raise ValueError(
        f"ppo.batch_size * ppo.num_minibatches = {rollout} must be a multiple"
        f" of ppo.num_envs={c.num_envs} (each iteration rolls out whole env"
        " batches)"
    )
  per_device = c.batch_size * c.num_minibatches // device_count
  if (c.batch_size * c.num_minibatches) % device_count or (
      per_device % c.num_minibatches
  ):
    raise ValueError(
        f"ppo.batch_size={c.batch_size} x num_minibatches must split evenly"
        f" over {device_count} devices"
    )
  if c.unroll_length < 1 or c.num_updates_per_batch < 1:
    raise ValueError("ppo.unroll_length and num_updates_per_batch must be >= 1")


# (field, test, the rule in words): hyperparameters outside these ranges
# train on silently and diverge or learn nothing.
_RANGES = (
    ("learning_rate", lambda v: v > 0, "> 0"),
    ("discounting", lambda v: 0 < v <= 1, "in (0, 1]"),
    ("gae_lambda", lambda v: 0 <= v <= 1, "in [0, 1]"),
    ("entropy_cost", lambda v: v >= 0, ">= 0"),
    ("clipping_epsilon", lambda v: v > 0, "> 0"),
    ("reward_scaling", lambda v: v > 0, "> 0"),
    ("init_noise_std", lambda v: v > 0, "> 0"),
    ("max_grad_norm", lambda v: v > 0, "> 0"),
    ("desired_kl", lambda v: v > 0, "> 0"),
    ("min_learning_rate", lambda v: v > 0, "> 0"),
)


def check_ranges(c) -> None:
  """One-line errors for PPO hyperparameters out of range (NaN included)."""
  for field, ok, rule in _RANGES:
    if not ok(c[field]):
      raise ValueError(f"ppo.{field}={c[field]!r}: must be {rule}")
  if c.learning_rate_schedule not in SCHEDULES:
    raise ValueError(
        f"ppo.learning_rate_schedule={c.learning_rate_schedule!r}: use one"
        f" of {', '.join(SCHEDULES)}")
  if (c.learning_rate_schedule == "adaptive_kl" and not
      c.min_learning_rate <= c.learning_rate <= c.max_learning_rate):
    raise ValueError(
        f"ppo.learning_rate={c.learning_rate} must lie in [min_learning_rate,"
        f" max_learning_rate] = [{c.min_learning_rate},"
        f" {c.max_learning_rate}] under the adaptive_kl schedule")


def _explicit(c):
  """A copy of `c` with the derived batch size written out."""
  c = c.copy_and_resolve_references()
  c.batch_size = batch_size(c)
  return c


@flax.struct.dataclass
class TrainState:
  params: ppo_losses.PPONetworkParams
  optimizer_state: Any
  normalizer_params: running_statistics.RunningStatisticsState
  iteration: jax.Array  # int32, PPO iterations done


class Run(NamedTuple):
  """Everything a training run carries between iterations."""

  train: TrainState  # replicated: leading axis = devices
  env: Any  # env State: [devices, envs per device, ...]
  key: jax.Array  # [devices, 2] per-device keys


def make_networks(c, observation_size, action_size):
  normalize = types.identity_observation_preprocessor
  if c.normalize_observations:
    normalize = running_statistics.normalize
    if c.get("obs_clip", 0.0):  # absent in configs saved before it existed
      normalize = functools.partial(normalize, max_abs_value=c.obs_clip)
  return ppo_networks.make_ppo_networks(
      observation_size,
      action_size,
      preprocess_observations_fn=normalize,
      policy_hidden_layer_sizes=tuple(c.policy_hidden_layer_sizes),
      value_hidden_layer_sizes=tuple(c.value_hidden_layer_sizes),
      policy_obs_key="state",
      value_obs_key="privileged_state",
      distribution_type="normal",
      noise_std_type="log",
      init_noise_std=c.init_noise_std,
  )


def make_optimizer(c):
  """Adam on both networks, each gradient clipped on its own, so a large
  value-loss gradient (value errors are ~100x the policy's) never shrinks
  the policy's step. The learning rate is a hyperparameter in the
  optimiser state (`set_learning_rate`), so an adaptive one is
  checkpointed and resumed with it, and a run may switch schedules (a CPU
  layout's fixed rate, a GPU layout's adaptive one) on resume."""

  def labels(params):
    return ppo_losses.PPONetworkParams(
        policy=jax.tree_util.tree_map(lambda _: "policy", params.policy),
        value=jax.tree_util.tree_map(lambda _: "value", params.value),
    )

  def both(learning_rate):
    clipped_adam = lambda: optax.chain(
        optax.clip_by_global_norm(c.max_grad_norm),
        optax.adam(learning_rate=learning_rate))
    return optax.multi_transform(
        {"policy": clipped_adam(), "value": clipped_adam()}, labels)

  return optax.inject_hyperparams(both)(learning_rate=c.learning_rate)


def adapted_learning_rate(c, lr, kl):
  """brax's adaptive-KL rule: the next learning rate after a minibatch
  whose mean KL (new policy from the rollout's) was `kl`."""
  lr = jp.where(kl > 2.0 * c.desired_kl,
                jp.maximum(c.min_learning_rate, lr / 1.5), lr)
  return jp.where((kl < c.desired_kl / 2.0) & (kl > 0.0),
                  jp.minimum(c.max_learning_rate, lr * 1.5), lr)


def set_learning_rate(opt_state, lr):
  """`opt_state` (an adaptive_kl optimiser's) with learning rate `lr`."""
  hyper = {**opt_state.hyperparams, "learning_rate": lr}
  return opt_state._replace(hyperparams=hyper)


def make_inference_fn(networks):
  return ppo_networks.make_inference_fn(networks, compute_value=True)


class Trainer:
  """Builds the pmapped PPO iteration for an env and a PPO config."""

  def __init__(self, env, c: ml_collections.ConfigDict, devices=None):
    self.env = env
    self.config = c
    devices = list(devices or jax.local_devices())
    if c.max_devices:
      devices = devices[: c.max_devices]
    self.devices = devices
    n = len(devices)
    check_layout(c, n)
    self.envs_per_device = c.num_envs // n
    self.unrolls = batch_size(c) * c.num_minibatches // c.num_envs
    self._adaptive_lr = c.learning_rate_schedule == "adaptive_kl"
    self.observation_size = env.observation_size
    self.networks = make_networks(c, self.observation_size, env.action_size)
    self.make_policy = make_inference_fn(self.networks)
    self.optimizer = make_optimizer(c)
    loss_fn = functools.partial(
        ppo_losses.compute_ppo_loss,
        ppo_network=self.networks,
        entropy_cost=c.entropy_cost,
        discounting=c.discounting,
        reward_scaling=c.reward_scaling,
        gae_lambda=c.gae_lambda,
        clipping_epsilon=c.clipping_epsilon,
        normalize_advantage=True,
    )
    self._loss_and_grad = gradients.loss_and_pgrad(
        loss_fn, pmap_axis_name=AXIS, has_aux=True
    )
    self.iteration = jax.pmap(
        self._iteration, axis_name=AXIS, devices=devices,
        donate_argnums=(0, 1),
    )
    self._reset = jax.pmap(jax.vmap(env.reset), devices=devices)
    # A StairEnv pools its envs' episodes into one curriculum table.
    self._shares_curriculum = hasattr(env, "share_curriculum")

  @property
  def steps_per_iteration(self) -> int:
    return steps_per_iteration(self.config)

  # ---------------------------------------------------------------- init --

  def init(self, seed: int, levels=None, table=None) -> Run:
    """A fresh run: networks, optimiser, normaliser and reset envs.

    `levels`: a curriculum.State per env ([devices, envs per device]) to
    start the envs at, e.g. a resumed run's; None draws them afresh.
    `table`: the population's curriculum.Table to start from (with
    `levels`; None = empty).
    """
    key = jax.random.PRNGKey(seed)
    key_policy, key_value, key_env, key_run = jax.random.split(key, 4)
    params = ppo_losses.PPONetworkParams(
        policy=self.networks.policy_network.init(key_policy),
        value=self.networks.value_network.init(key_value),
    )
    obs_spec = jax.tree_util.tree_map(
        lambda s: jax.ShapeDtypeStruct(s[-1:], jp.float32),
        self.observation_size,
        is_leaf=lambda x: isinstance(x, tuple),
    )
    train = TrainState(
        params=params,
        optimizer_state=self.optimizer.init(params),
        normalizer_params=running_statistics.init_state(obs_spec),
        iteration=jp.zeros((), jp.int32),
    )
    n = len(self.devices)
    env_keys = jax.random.split(key_env, self.config.num_envs).reshape(
        n, self.envs_per_device, -1
    )
    if levels is None:
      env_state = self._reset(env_keys)
    else:  # a StairEnv's curriculum states
      if table is None:
        table = self.env.empty_table()
      tables = jax.tree_util.tree_map(
          lambda t: np.broadcast_to(np.asarray(t), env_keys.shape[:2]
                                    + np.shape(t)), table)
      reset_at = jax.pmap(jax.vmap(self.env.reset_at), devices=self.devices)
      env_state = reset_at(env_keys, levels, tables)
    if self.config.stagger_start and hasattr(self.env, "stagger"):
      stagger = jax.pmap(jax.vmap(self.env.stagger), devices=self.devices)
      keys = jax.vmap(jax.vmap(lambda k: jax.random.fold_in(k, 1)))(env_keys)
      env_state = stagger(env_state, keys)
    run = Run(
        train=self.replicate(train),
        env=self.shard(list(_split(env_state, n))),
        key=self.shard(list(jax.random.split(key_run, n))),
    )
    return strong(run)

  def replicate(self, tree):
    return compat.device_put_replicated(tree, self.devices)

  def shard(self, per_device: list):
    """[devices] list of pytrees -> one pytree with a leading device axis."""
    return compat.device_put_sharded(per_device, self.devices)

  # ----------------------------------------------------------- iteration --

  def _unroll(self, policy, env_state, key):
    """unroll_length env steps; returns transitions and metric sums."""

    def step(carry, _):
      state, k, sums = carry
      k, k_act = jax.random.split(k)
      action, extras = policy(state.obs, k_act)
      nstate = jax.vmap(self.env.step)(state, action)
      if self._shares_curriculum:
        nstate = self.env.share_curriculum(nstate, AXIS)
      transition = types.Transition(
          observation=state.obs,
          action=action,
          reward=nstate.reward,
          discount=1.0 - nstate.done,
          next_observation=nstate.obs,
          extras={
              "policy_extras": extras,
              "state_extras": {
                  "truncation": nstate.info["truncation"],
                  "time_out": nstate.info["time_out"],
              },
          },
      )
      sums = jax.tree_util.tree_map(
          lambda s, m: s + jp.sum(m), sums, nstate.metrics
      )
      return (nstate, k, sums), transition

    zeros = jax.tree_util.tree_map(lambda m: jp.zeros(()), env_state.metrics)
    (env_state, _, sums), data = jax.lax.scan(
        step, (env_state, key, zeros), None, length=self.config.unroll_length
    )
    return env_state, data, sums

  def _iteration(self, train: TrainState, env_state, key):
    c = self.config
    key, key_unroll, key_sgd = jax.random.split(key, 3)
    policy = self.make_policy(
        (train.normalizer_params, train.params.policy, train.params.value)
    )

    def unroll(carry, _):
      state, k, sums = carry
      k, k_u = jax.random.split(k)
      state, data, s = self._unroll(policy, state, k_u)
      sums = jax.tree_util.tree_map(jp.add, sums, s)
      return (state, k, sums), data

    zeros = jax.tree_util.tree_map(lambda m: jp.zeros(()), env_state.metrics)
    (env_state, _, sums), data = jax.lax.scan(
        unroll, (env_state, key_unroll, zeros), None, length=self.unrolls
    )
    # [unrolls, T, B, ...] -> [unrolls * B, T, ...]
    data = jax.tree_util.tree_map(lambda x: jp.swapaxes(x, 1, 2), data)
    data = jax.tree_util.tree_map(
        lambda x: jp.reshape(x, (-1,) + x.shape[2:]), data
    )
    # Bootstrap the value at time-outs (brax's bootstrap_on_timeout).
    time_out = data.extras["state_extras"]["time_out"]
    value = data.extras["policy_extras"]["value"]
    data = data._replace(reward=data.reward + c.discounting * time_out * value)

    # Under adaptive_kl the normaliser moves after the update (brax's
    # order), so the KL compares the policy with the rollout's own.
    normalizer = train.normalizer_params
    if c.normalize_observations and not self._adaptive_lr:
      normalizer = running_statistics.update(
          normalizer, data.observation, pmap_axis_name=AXIS
      )

    def minibatch(carry, batch):
      opt_state, params, k = carry
      k, k_loss = jax.random.split(k)
      (_, metrics), grads = self._loss_and_grad(
          params, normalizer, batch, k_loss
      )
      if self._adaptive_lr:
        kl = jax.lax.pmean(metrics["kl_mean"], AXIS)
        lr = adapted_learning_rate(
            c, opt_state.hyperparams["learning_rate"], kl)
      else:
        lr = jp.asarray(c.learning_rate, jp.float32)
      opt_state = set_learning_rate(opt_state, lr)
      metrics = {**metrics, "learning_rate": lr}
      updates, opt_state = self.optimizer.update(grads, opt_state)
      params = optax.apply_updates(params, updates)
      return (opt_state, params, k), metrics

    def epoch(carry, _):
      opt_state, params, k = carry
      k, k_perm, k_mb = jax.random.split(k, 3)

      def shuffle(x):
        x = jax.random.permutation(k_perm, x)
        return jp.reshape(x, (c.num_minibatches, -1) + x.shape[1:])

      batches = jax.tree_util.tree_map(shuffle, data)
      (opt_state, params, _), metrics = jax.lax.scan(
          minibatch, (opt_state, params, k_mb), batches
      )
      return (opt_state, params, k), metrics

    (opt_state, params, _), loss_metrics = jax.lax.scan(
        epoch,
        (train.optimizer_state, train.params, key_sgd),
        None,
        length=c.num_updates_per_batch,
    )
    loss_metrics = jax.tree_util.tree_map(jp.mean, loss_metrics)
    if c.normalize_observations and self._adaptive_lr:
      normalizer = running_statistics.update(
          normalizer, data.observation, pmap_axis_name=AXIS
      )
    train = TrainState(
        params=params,
        optimizer_state=opt_state,
        normalizer_params=normalizer,
        iteration=train.iteration + 1,
    )
    sums = jax.lax.psum(sums, AXIS)
    loss_metrics = jax.lax.pmean(loss_metrics, AXIS)
    return train, env_state, key, (sums, loss_metrics)

  # ------------------------------------------------------------- metrics --

  def summarize(self, sums, loss_metrics) -> dict[str, float]:
    """Per-iteration means: per-step metrics over all steps, episode
    metrics over the episodes that ended; a `P/episodes`, `P/successes`
    pair of counts (a staircase's, `stairs/NAME`) gives `P/share` of the
    ended episodes and `P/success`, their success rate."""
    sums = jax.tree_util.tree_map(lambda x: float(np.asarray(x)[0]), sums)
    steps = float(self.steps_per_iteration)
    episodes = sums.get("episode/done", 0.0)
    out = {"episode/count": episodes}
    for k, v in sums.items():
      if k == "episode/done":
        continue
      if k.endswith("/successes"):
        prefix = k[:-len("/successes")]
        ended = sums.get(f"{prefix}/episodes", 0.0)
        out[f"{prefix}/success"] = v / ended if ended else float("nan")
        out[f"{prefix}/share"] = (ended / episodes if episodes
                                  else float("nan"))
      elif k.endswith("/episodes") and f"{k[:-9]}/successes" in sums:
        continue
      elif k.startswith("episode/"):
        out[k] = v / episodes if episodes else float("nan")
      else:
        out[k] = v / steps
    for k, v in loss_metrics.items():
      out[f"loss/{k}"] = float(np.asarray(v)[0])
    return out


def strong(tree):
  """Strips weak types so the first iteration's inputs match its outputs
  (otherwise the pmapped iteration compiles twice)."""
  return jax.tree_util.tree_map(
      lambda x: jax.lax.convert_element_type(x, x.dtype)
      if isinstance(x, jax.Array) and x.weak_type else x,
      tree,
  )


def _split(tree, n):
  return [jax.tree_util.tree_map(lambda x, i=i: x[i], tree) for i in range(n)]


def unreplicate(tree):
  return jax.tree_util.tree_map(lambda x: x[0], tree)


def policy_params(train: TrainState):
  """(normalizer, policy, value) of an unreplicated TrainState."""
  return (train.normalizer_params, train.params.policy, train.params.value)


Callback = Callable[[int, dict[str, float]], None]
