"""Orbax checkpoints of a whole training run, and policies for inference.

A checkpoint (workdir/checkpoints/<env_steps>/) holds these items:
  state   the TrainState (parameters, optimiser, normaliser, iteration), the
          per-device random keys and the envs' curriculum states;
  env     (unless train.checkpoint_env is off) the environments' State
          (physics data, TG phases...): with it `--resume` continues exactly
          where the run stopped, without it on fresh envs;
  policy  (normaliser, policy, value) parameters, enough for inference;
  meta    JSON: env steps, observation and action sizes, device count, the
          full config and a SHA-256 of every stored array (`sha256`).
`export_policy` writes only policy + meta (for models/policies/), and
`load_policy` reads a workdir, a checkpoint step or an exported policy.
Arrays are restored as numpy, so a checkpoint loads on any device.

Loading checks every array against its digest, so flipped bytes in a data
file fail loudly instead of loading as slightly different weights; every
damaged, partial or unparsable checkpoint raises one CheckpointError with a
one-line fix. Checkpoints written before digests existed (no `sha256` in
meta) still load, unverified.
"""

import hashlib
import json
import os
import pathlib
import shutil
import tempfile
from typing import Any

import jax
import ml_collections
import numpy as np
import orbax.checkpoint as ocp

FORMAT = "quadchair-ppo-1"
# What load_policy and --resume read from meta; a meta without one of them
# is not a checkpoint this code wrote.
META_KEYS = ("config", "observation_size", "action_size", "device_count")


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
      item_names=("state", "env", "policy", "meta"),
  )


def _flat(tree) -> dict[str, np.ndarray]:
  """Leaves by position, zero-size ones dropped (orbax cannot store them)."""
  leaves = jax.tree_util.tree_leaves(_to_numpy(tree))
  return {f"{i:05d}": x for i, x in enumerate(leaves) if x.size}


def _sha256(x) -> str:
  """'DTYPE:HEX', the SHA-256 of an array's dtype, shape and bytes.

  The dtype leads so that an array restored as another dtype (orbax casts
  to the template's: a float32 scalar comes back float64) is cast back
  before it is checked.
  """
  x = np.ascontiguousarray(x)
  h = hashlib.sha256(f"{x.dtype.str}{x.shape}".encode())
  h.update(x.tobytes())
  return f"{x.dtype.str}:{h.hexdigest()}"


def _matches(x, digest) -> bool:
  dtype = str(digest).split(":", 1)[0]
  try:
    x = np.asarray(x).astype(dtype, copy=False)
  except TypeError:
    return False
  return _sha256(x) == digest


def digests(tree) -> dict[str, str]:
  """SHA-256 of every stored leaf of `tree`, keyed as `_flat` keys them."""
  return _digests(_flat(tree))


def _digests(flat: dict) -> dict[str, str]:
  return {k: _sha256(v) for k, v in flat.items()}


def fingerprint(tree) -> str:
  """One SHA-256 over all arrays of `tree`: same weights, same id."""
  h = hashlib.sha256()
  for key, digest in sorted(digests(tree).items()):
    h.update(f"{key}:{digest};".encode())
  return h.hexdigest()


def _verify(flat: dict, expected: dict | None, where: str) -> None:
  """Raises CheckpointError unless `flat`'s arrays match their digests."""
  if expected is None:
    return  # written before digests existed: loads unverified
  if set(flat) != set(expected):
    raise CheckpointError(
        f"{where} holds {len(flat)} arrays, its metadata lists"
        f" {len(expected)}: it was written by another layout or is damaged"
    )
  bad = [k for k in sorted(flat) if not _matches(flat[k], expected[k])]
  if bad:
    raise CheckpointError(
        f"{where}: {len(bad)} of {len(flat)} arrays (first: #{int(bad[0])})"
        " differ from their SHA-256 in the metadata: the files are damaged;"
        " restore them from a copy or use another checkpoint"
    )


def _check_meta(meta, where: str) -> dict:
  """`meta` if it has what loading needs, else a one-line CheckpointError."""
  if not isinstance(meta, dict) or meta.get("format") != FORMAT:
    found = meta.get("format") if isinstance(meta, dict) else None
    raise CheckpointError(
        f"{where} is not a quadchair checkpoint (format {found!r})"
    )
  missing = [k for k in META_KEYS if k not in meta]
  if not missing and not (isinstance(meta["config"], dict)
                          and {"env", "ppo"} <= set(meta["config"])):
    missing = ["env/ppo config"]
  if not missing and not isinstance(meta.get("sha256", {}), dict):
    missing = ["readable sha256"]
  if missing:
    what = f"no {missing[0]}"
    raise CheckpointError(
        f"{where}: its metadata has {what}; it is damaged or was not written"
        " by quadchair: export or train it again"
    )
  return meta


def _unflat(flat: dict, template):
  leaves, treedef = jax.tree_util.tree_flatten(_to_numpy(template))
  out = [flat.get(f"{i:05d}", x) for i, x in enumerate(leaves)]
  return jax.tree_util.tree_unflatten(treedef, out)


def save(mngr: ocp.CheckpointManager, step: int, state, policy, meta: dict,
         env=None):
  """Writes one checkpoint synchronously (orbax commits it atomically)."""
  policy = _to_numpy(policy)
  flat = {"state": _flat(state)}  # stored as flat dicts, keyed by position
  if env is not None:
    flat["env"] = _flat(env)
  sha = {k: _digests(v) for k, v in flat.items()}
  meta = {**meta, "format": FORMAT, "env_steps": int(step),
          "sha256": {**sha, "policy": digests(policy)}}
  items = {k: ocp.args.StandardSave(v) for k, v in flat.items()}
  items["policy"] = ocp.args.StandardSave(policy)
  items["meta"] = ocp.args.JsonSave(meta)
  mngr.save(int(step), args=ocp.args.Composite(**items), force=True)
  mngr.wait_until_finished()


def latest_step(mngr: ocp.CheckpointManager) -> int | None:
  return mngr.latest_step()


def restore_state(mngr: ocp.CheckpointManager, step: int, template,
                  item: str = "state"):
  """Restores the `state` (or `env`) item into the structure of
  `template`."""
  target = _flat(
      jax.tree_util.tree_map(
          lambda x: np.zeros(np.shape(x), np.asarray(x).dtype), template
      )
  )
  try:
    out = mngr.restore(
        step,
        args=ocp.args.Composite(**{item: ocp.args.StandardRestore(target)}),
    )
    restored = out[item]
    missing = set(target) - set(restored)
    if missing:
      raise KeyError(f"{len(missing)} arrays missing")
  except Exception as e:  # orbax raises many types for damaged files
    raise CheckpointError(
        f"checkpoint {mngr.directory / str(step)} cannot be restored"
        f" ({type(e).__name__}: {_first_line(e, 200)}); start a new"
        " --workdir or remove that step"
    ) from None
  expected = read_meta(mngr, step).get("sha256", {}).get(item)
  _verify(restored, expected, f"{item} of {mngr.directory / str(step)}")
  return _unflat(restored, template)


def _first_line(e: Exception, n: int) -> str:
  lines = str(e).splitlines()
  return lines[0][:n] if lines else ""


def read_meta(mngr: ocp.CheckpointManager, step: int) -> dict:
  try:
    out = mngr.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))
  except Exception as e:  # pylint: disable=broad-except
    raise CheckpointError(
        f"checkpoint {mngr.directory / str(step)} has no readable metadata"
        f" ({type(e).__name__}); it is partial or damaged"
    ) from None
  return _check_meta(out.meta, str(mngr.directory / str(step)))


def export_policy(out_dir: pathlib.Path, policy, meta: dict,
                  overwrite: bool = False) -> None:
  """Writes policy parameters and metadata only (small; for shipping).

  The export is written next to `out_dir` and moved into place, so a
  failure leaves no half-written export and an existing one intact; an
  existing `out_dir` is replaced only with `overwrite`.
  """
  out_dir = pathlib.Path(out_dir).absolute()
  if out_dir.exists() and not overwrite and (
      not out_dir.is_dir() or any(out_dir.iterdir())
  ):
    raise CheckpointError(
        f"{out_dir} already exists: choose another folder, or replace it"
        " (--force)"
    )
  try:
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.",
                                        dir=out_dir.parent))
  except OSError as e:
    raise CheckpointError(f"cannot write {out_dir}: {e.strerror}") from None
  try:
    ckptr = ocp.StandardCheckpointer()
    ckptr.save(tmp / "params", _to_numpy(policy))
    ckptr.wait_until_finished()
    meta = {**meta, "format": FORMAT, "sha256": {"policy": digests(policy)}}
    (tmp / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True))
    if out_dir.exists():
      old = out_dir.with_name(f"{tmp.name}.old")
      os.replace(out_dir, old)
      os.replace(tmp, out_dir)
      shutil.rmtree(old)
    else:
      os.replace(tmp, out_dir)
  finally:
    shutil.rmtree(tmp, ignore_errors=True)


def _read_export_meta(path: pathlib.Path) -> dict:
  """The export's meta.json, or a one-line CheckpointError."""
  try:
    meta = json.loads((path / "meta.json").read_text())
  except FileNotFoundError:
    raise CheckpointError(
        f"{path} has params/ but no meta.json: the export is partial;"
        " export it again"
    ) from None
  except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
    raise CheckpointError(
        f"{path / 'meta.json'} cannot be read ({type(e).__name__}:"
        f" {_first_line(e, 120)}): the export is damaged; export it again"
    ) from None
  return _check_meta(meta, str(path))


def _policy_template(meta: dict):
  """A zero (normaliser, policy, value) tree for the saved sizes."""
  try:
    return _build_policy_template(meta)
  except (KeyError, TypeError, ValueError, AttributeError) as e:
    raise CheckpointError(
        f"the metadata's config and sizes do not describe a policy"
        f" ({type(e).__name__}: {_first_line(e, 120)}); the checkpoint is"
        " damaged or from another version"
    ) from None


def _build_policy_template(meta: dict):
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
  if (path / "params").exists():
    meta = _read_export_meta(path)
    networks, template = _policy_template(meta)
    try:
      params = ocp.StandardCheckpointer().restore(path / "params", template)
    except Exception as e:  # pylint: disable=broad-except
      raise CheckpointError(
          f"{path / 'params'} cannot be restored ({type(e).__name__}); the"
          " export is partial or damaged: export it again"
      ) from None
    _verify(_flat(params), meta.get("sha256", {}).get("policy"), str(path))
    return networks, tuple(params), meta
  if (path / "meta.json").is_file():
    raise CheckpointError(
        f"{path} has meta.json but no params/: the export is partial;"
        " export it again"
    )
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
        f" ({type(e).__name__}: {_first_line(e, 160)}); it is"
        " damaged or was written by another network layout"
    ) from None
  _verify(_flat(out.policy), meta.get("sha256", {}).get("policy"),
          f"policy of {ckpt_root / str(step)}")
  return networks, tuple(out.policy), meta


CARD = "eval.json"  # an export's model-card report (experiments/ship.py)


def card_settings(path) -> tuple:
  """The env settings an exported policy's card was evaluated with beyond
  its trained config (eval.json's `eval_override`: what the policy does not
  command, such as the chair's controllers), as (dotted key under env, raw
  value) pairs; () for a checkpoint or an export without a card."""
  card = pathlib.Path(path) / CARD
  if not card.is_file():
    return ()
  try:
    pairs = json.loads(card.read_text()).get("eval_override", [])
    return tuple((str(k), str(v)) for k, v in pairs)
  except (OSError, ValueError, AttributeError, TypeError):
    raise CheckpointError(
        f"{card} is not a model card's JSON with an eval_override list of"
        " [key, value] pairs: ship the policy again or delete the file"
    ) from None


def describe_settings(pairs) -> str:
  """`key=value, ...` of card settings, for the line that says so."""
  return ", ".join(f"{k}={v}" for k, v in pairs)
