"""Orbax checkpoints of a whole training run, and policies for inference.

A checkpoint (workdir/checkpoints/<env_steps>/) holds three items:
  state   the TrainState (parameters, optimiser, normaliser, iteration), the
          environments' State (MJX data, TG phases, curriculum levels...) and
          the per-device random keys: everything `--resume` needs to continue
          exactly where the run stopped;
  policy  (normaliser, policy, value) parameters, enough for inference;
  meta    JSON: env steps, observation and action sizes, device count and the
          full config.
`export_policy` writes only policy + meta (for models/policies/), and
`load_policy` reads a workdir, a checkpoint step or an exported policy.
Arrays are restored as numpy, so a checkpoint loads on any device.
"""

import json
import pathlib
from typing import Any

import jax
import ml_collections
import numpy as np
import orbax.checkpoint as ocp

FORMAT = "quadchair-ppo-1"


class CheckpointError(ValueError):
  """A missing, partial or mismatched checkpoint; says what to do."""


def _to_numpy(tree):
  return jax.tree_util.tree_map(np.asarray, jax.device_get(tree))


def manager(directory: pathlib.Path, keep: int = 3) -> ocp.CheckpointManager:
  return ocp.CheckpointManager(
      pathlib.Path(directory).absolute(),
      options=ocp.CheckpointManagerOptions(
          max_to_keep=keep, create=True, enable_async_checkpointing=False
      ),
      item_names=("state", "policy", "meta"),
  )


def _flat(tree) -> dict[str, np.ndarray]:
  """Leaves by position, zero-size ones dropped (orbax cannot store them)."""
  leaves = jax.tree_util.tree_leaves(_to_numpy(tree))
  return {f"{i:05d}": x for i, x in enumerate(leaves) if x.size}


def _unflat(flat: dict, template):
  leaves, treedef = jax.tree_util.tree_flatten(_to_numpy(template))
  out = [flat.get(f"{i:05d}", x) for i, x in enumerate(leaves)]
  return jax.tree_util.tree_unflatten(treedef, out)


def save(mngr: ocp.CheckpointManager, step: int, state, policy, meta: dict):
  """Writes one checkpoint synchronously (orbax commits it atomically)."""
  meta = {**meta, "format": FORMAT, "env_steps": int(step)}
  mngr.save(
      int(step),
      args=ocp.args.Composite(
          state=ocp.args.StandardSave(_flat(state)),
          policy=ocp.args.StandardSave(_to_numpy(policy)),
          meta=ocp.args.JsonSave(meta),
      ),
      force=True,
  )
  mngr.wait_until_finished()


def latest_step(mngr: ocp.CheckpointManager) -> int | None:
  return mngr.latest_step()


def restore_state(mngr: ocp.CheckpointManager, step: int, template):
  """Restores the `state` item into the structure of `template`."""
  target = _flat(
      jax.tree_util.tree_map(
          lambda x: np.zeros(np.shape(x), np.asarray(x).dtype), template
      )
  )
  try:
    out = mngr.restore(
        step,
        args=ocp.args.Composite(state=ocp.args.StandardRestore(target)),
    )
    missing = set(target) - set(out.state)
    if missing:
      raise KeyError(f"{len(missing)} arrays missing")
  except Exception as e:  # orbax raises many types for damaged files
    raise CheckpointError(
        f"checkpoint {mngr.directory / str(step)} cannot be restored"
        f" ({type(e).__name__}: {str(e).splitlines()[0][:200]}); start a new"
        " --workdir or remove that step"
    ) from None
  return _unflat(out.state, template)


def read_meta(mngr: ocp.CheckpointManager, step: int) -> dict:
  try:
    out = mngr.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))
  except Exception as e:  # pylint: disable=broad-except
    raise CheckpointError(
        f"checkpoint {mngr.directory / str(step)} has no readable metadata"
        f" ({type(e).__name__}); it is partial or damaged"
    ) from None
  meta = dict(out.meta)
  if meta.get("format") != FORMAT:
    raise CheckpointError(
        f"{mngr.directory / str(step)} is not a quadchair checkpoint"
        f" (format {meta.get('format')!r})"
    )
  return meta


def export_policy(out_dir: pathlib.Path, policy, meta: dict) -> None:
  """Writes policy parameters and metadata only (small; for shipping)."""
  out_dir = pathlib.Path(out_dir).absolute()
  out_dir.mkdir(parents=True, exist_ok=True)
  ckptr = ocp.StandardCheckpointer()
  target = out_dir / "params"
  ckptr.save(target, _to_numpy(policy), force=True)
  ckptr.wait_until_finished()
  (out_dir / "meta.json").write_text(
      json.dumps({**meta, "format": FORMAT}, indent=1, sort_keys=True)
  )


def _policy_template(meta: dict):
  """An abstract (normaliser, policy, value) tree for the saved sizes."""
  from quadchair import compat  # pylint: disable=import-outside-toplevel

  compat.import_mjx_quietly()
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  cfg = ml_collections.ConfigDict(meta["config"])
  obs_size = {k: tuple(v) for k, v in meta["observation_size"].items()}
  networks = ppo.make_networks(cfg.ppo, obs_size, meta["action_size"])
  key = jax.random.PRNGKey(0)
  from brax.training.acme import running_statistics  # pylint: disable=g-import-not-at-top,import-outside-toplevel
  import jax.numpy as jp  # pylint: disable=import-outside-toplevel

  spec = jax.tree_util.tree_map(
      lambda s: jax.ShapeDtypeStruct(s[-1:], jp.float32), obs_size,
      is_leaf=lambda x: isinstance(x, tuple),
  )
  params = (
      running_statistics.init_state(spec),
      networks.policy_network.init(key),
      networks.value_network.init(key),
  )
  return networks, _to_numpy(params)


def load_policy(path) -> tuple[Any, Any, dict]:
  """Loads (networks, params, meta) from a workdir, a step dir or an export.

  Raises CheckpointError with a one-line reason when nothing loadable is
  there.
  """
  path = pathlib.Path(path).absolute()
  if not path.exists():
    raise CheckpointError(f"no checkpoint at {path}: the path does not exist")
  if (path / "meta.json").is_file() and (path / "params").exists():
    meta = json.loads((path / "meta.json").read_text())
    if meta.get("format") != FORMAT:
      raise CheckpointError(f"{path} is not a quadchair policy export")
    networks, template = _policy_template(meta)
    try:
      params = ocp.StandardCheckpointer().restore(path / "params", template)
    except Exception as e:  # pylint: disable=broad-except
      raise CheckpointError(
          f"{path / 'params'} cannot be restored ({type(e).__name__}); the"
          " export is partial or damaged"
      ) from None
    return networks, tuple(params), meta
  ckpt_root, step = path, None
  if (path / "checkpoints").is_dir():
    ckpt_root = path / "checkpoints"
  elif path.name.isdigit() and path.parent.is_dir():
    ckpt_root, step = path.parent, int(path.name)
  mngr = manager(ckpt_root)
  step = mngr.latest_step() if step is None else step
  if step is None:
    raise CheckpointError(
        f"no finished checkpoint under {ckpt_root}: train first, or point at"
        " a workdir, a checkpoints/<step> folder or an exported policy"
    )
  meta = read_meta(mngr, step)
  networks, template = _policy_template(meta)
  try:
    out = mngr.restore(
        step,
        args=ocp.args.Composite(policy=ocp.args.StandardRestore(template)),
    )
  except Exception as e:  # pylint: disable=broad-except
    raise CheckpointError(
        f"policy of {ckpt_root / str(step)} cannot be restored"
        f" ({type(e).__name__}: {str(e).splitlines()[0][:160]}); it is"
        " damaged or was written by another network layout"
    ) from None
  return networks, tuple(out.policy), meta
