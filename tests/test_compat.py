"""The jax/brax compatibility shim (brax 0.14.2 on jax >= 0.10)."""

import types

import jax
import jax.numpy as jp
import numpy as np

from quadchair import compat


def test_replicates_along_a_device_axis():
  devices = jax.local_devices()
  tree = {"w": jp.arange(6.0).reshape(2, 3), "n": jp.int32(7)}
  out = compat.device_put_replicated(tree, devices)
  assert out["w"].shape == (len(devices), 2, 3)
  assert out["n"].shape == (len(devices),)
  np.testing.assert_array_equal(np.asarray(out["w"])[0], np.asarray(tree["w"]))
  # pmap consumes it as it consumed the removed jax function's output.
  total = jax.pmap(lambda t: t["w"].sum() + t["n"])(out)
  np.testing.assert_allclose(np.asarray(total), 15.0 + 7)


def test_install_fills_the_gap_only():
  """jax >= 0.10 lacks the function: install adds it; else leaves jax be."""
  lacking = types.SimpleNamespace()
  compat.install(lacking)
  assert lacking.device_put_replicated is compat.device_put_replicated
  original = object()
  having = types.SimpleNamespace(device_put_replicated=original)
  compat.install(having)
  assert having.device_put_replicated is original


def test_brax_runs_on_the_shim(monkeypatch):
  """brax's own call site (pmap.bcast_local_devices) works with the shim."""
  from brax.training import pmap  # pylint: disable=import-outside-toplevel

  monkeypatch.setattr(jax, "device_put_replicated",
                      compat.device_put_replicated, raising=False)
  out = pmap.bcast_local_devices({"x": jp.ones(3)}, 1)
  assert out["x"].shape == (1, 3)
  assert float(jax.pmap(lambda t: t["x"].sum())(out)[0]) == 3.0
