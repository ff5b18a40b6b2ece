"""Compatibility shims for the pinned jax / brax / mujoco-mjx versions.

brax 0.14.2 calls `jax.device_put_replicated`, which jax 0.10 removed. The
shim restores it with the documented replacement: stack one copy per device
and place the stack with a NamedSharding over a 1-D mesh, so shard i lives on
device i and `jax.pmap` consumes it as before.

mujoco-mjx 3.17 `print`s "Failed to import warp: No module named 'warp'" (and
the same for mujoco_warp) on import when the optional warp-lang is absent, as
on the CPU and GPU machines here: `import_mjx_quietly` drops those two lines.
Call it where MJX would first be imported (after MUJOCO_GL is set: importing
mujoco reads it).
"""

import contextlib
import io
import sys

import jax
import numpy as np


def device_put_replicated(x, devices):
  """Replicates pytree `x` along a new leading axis, one copy per device."""
  devices = list(devices)
  mesh = jax.sharding.Mesh(np.array(devices), ("i",))
  sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("i"))

  def put(leaf):
    leaf = np.asarray(leaf)
    stacked = np.broadcast_to(leaf, (len(devices),) + leaf.shape)
    return jax.device_put(np.ascontiguousarray(stacked), sharding)

  return jax.tree_util.tree_map(put, x)


def device_put_sharded(shards, devices):
  """Stacks per-device pytrees along a new leading axis, shard i on device i.

  Same layout as `device_put_replicated`, so pmapped functions see identical
  input shardings on their first and later calls (no second compilation).
  """
  devices = list(devices)
  mesh = jax.sharding.Mesh(np.array(devices), ("i",))
  sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("i"))
  stacked = jax.tree_util.tree_map(
      lambda *xs: np.stack([np.asarray(x) for x in xs]), *shards
  )
  return jax.tree_util.tree_map(lambda x: jax.device_put(x, sharding), stacked)


def install(module=jax):
  """Adds the shim to `module` (jax) where the running version lacks it."""
  if "device_put_replicated" not in dir(module):
    module.device_put_replicated = device_put_replicated


def import_mjx_quietly() -> None:
  """Imports mujoco.mjx, dropping only its "no module named warp" lines.

  They go to stdout, so they would also corrupt `--print-config`'s JSON;
  any other output of the import (a broken warp install) still shows.
  """
  if "mujoco.mjx" in sys.modules:
    return
  out = io.StringIO()
  with contextlib.redirect_stdout(out):
    import mujoco.mjx  # pylint: disable=import-outside-toplevel,unused-import
  for line in out.getvalue().splitlines():
    if not (line.startswith("Failed to import")
            and line.endswith("No module named 'warp'")):
      print(line)
