"""Checkpoint integrity (issue 16, item 3): digests, damaged and partial files.

Every failure is one CheckpointError line that says what to do; nothing is
loaded from a file whose bytes differ from what was saved.
"""

import json
import shutil

import jax
import numpy as np
import pytest

from quadchair import checkpoint
from quadchair import export
from quadchair import train


@pytest.fixture
def copy(zero_policy, tmp_path):
  """A private copy of the export, free to damage."""
  return shutil.copytree(zero_policy, tmp_path / "policy")


def _largest_file(folder):
  return max((f for f in folder.rglob("*") if f.is_file()),
             key=lambda f: f.stat().st_size)


def _flip(path, n=200):
  data = bytearray(path.read_bytes())
  mid = len(data) // 2
  for i in range(mid, min(mid + n, len(data))):
    data[i] ^= 0xFF
  path.write_bytes(bytes(data))


def _one_line_error(path, match):
  with pytest.raises(checkpoint.CheckpointError, match=match) as e:
    checkpoint.load_policy(path)
  assert "\n" not in str(e.value)
  return str(e.value)


def _meta(path):
  return json.loads((path / "meta.json").read_text())


def test_export_has_a_digest_per_array_and_loads(zero_policy):
  _, params, meta = checkpoint.load_policy(zero_policy)
  leaves = jax.tree_util.tree_leaves(params)
  digests = meta["sha256"]["policy"]
  assert len(digests) == len(leaves) > 10
  assert len(set(digests.values())) > 1
  for leaf, digest in zip(leaves, (digests[k] for k in sorted(digests))):
    dtype, hexdigest = digest.split(":")
    assert dtype == np.asarray(leaf).dtype.str and len(hexdigest) == 64


def test_flipped_bytes_in_an_array_chunk_are_caught(copy):
  _flip(_largest_file(copy / "params" / "ocdbt.process_0" / "d"))
  _one_line_error(copy, "differ from their SHA-256")


def test_a_changed_digest_is_caught(copy):
  meta = _meta(copy)
  key = sorted(meta["sha256"]["policy"])[3]
  meta["sha256"]["policy"][key] = "<f4:" + "0" * 64
  (copy / "meta.json").write_text(json.dumps(meta))
  _one_line_error(copy, "1 of .* arrays .first: #3. differ")


def test_truncated_data_file(copy):
  chunk = _largest_file(copy / "params")
  chunk.write_bytes(chunk.read_bytes()[: chunk.stat().st_size // 2])
  _one_line_error(copy, "cannot be restored|differ from their SHA-256")


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"format": "quadchair-ppo-1", "config": {', "meta.json cannot be"
         " read .JSONDecodeError"),
        ("\xff\xfe", "meta.json cannot be read"),
        ("[1, 2]", "is not a quadchair checkpoint"),
        ('{"format": "other"}', "is not a quadchair checkpoint"),
    ],
)
def test_broken_meta_json(copy, text, match):
  (copy / "meta.json").write_bytes(text.encode("latin-1"))
  _one_line_error(copy, match)


@pytest.mark.parametrize("key", ["config", "observation_size", "action_size",
                                 "device_count"])
def test_meta_without_a_required_key(copy, key):
  meta = _meta(copy)
  del meta[key]
  (copy / "meta.json").write_text(json.dumps(meta))
  _one_line_error(copy, f"metadata has no {key}")


def test_meta_whose_config_does_not_build_a_network(copy):
  meta = _meta(copy)
  meta["config"]["ppo"]["policy_hidden_layer_sizes"] = "wide"
  (copy / "meta.json").write_text(json.dumps(meta))
  _one_line_error(copy, "do not describe a policy")


def test_partial_export(copy, tmp_path):
  shutil.rmtree(copy / "params")
  _one_line_error(copy, "meta.json but no params/: the export is partial")
  other = shutil.copytree(copy.parent / "policy", tmp_path / "other")
  (other / "params").mkdir()
  (other / "meta.json").unlink()
  _one_line_error(other, "params/ but no meta.json: the export is partial")


def test_an_export_without_digests_still_loads(zero_policy, copy):
  meta = _meta(copy)
  del meta["sha256"]
  (copy / "meta.json").write_text(json.dumps(meta))
  _, old, _ = checkpoint.load_policy(copy)
  _, new, _ = checkpoint.load_policy(zero_policy)
  a, b = jax.tree_util.tree_leaves(old), jax.tree_util.tree_leaves(new)
  assert len(a) == len(b)
  for x, y in zip(a, b):
    np.testing.assert_array_equal(x, y)


def test_export_never_overwrites_without_force(zero_policy, tmp_path, capsys):
  out = tmp_path / "out"
  assert export.main([str(zero_policy), str(out)]) == 0
  before = (out / "meta.json").read_text()
  assert export.main([str(zero_policy), str(out)]) == 2
  assert "already exists" in capsys.readouterr().err
  assert (out / "meta.json").read_text() == before
  assert export.main([str(zero_policy), str(out), "--force"]) == 0
  assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temp
  checkpoint.load_policy(out)


def test_export_to_an_unwritable_place_is_one_line(zero_policy, tmp_path,
                                                   capsys):
  (tmp_path / "file").write_text("not a folder")
  assert export.main([str(zero_policy), str(tmp_path / "file" / "out")]) == 2
  err = capsys.readouterr().err.strip()
  assert err.startswith("error: cannot write") and "\n" not in err


# ------------------------------------------------- training checkpoints --


@pytest.fixture
def run_dir(zero_policy, tmp_path):
  """A workdir with one checkpoint: a small state tree, a real policy."""
  _, params, meta = checkpoint.load_policy(zero_policy)
  state = {"w": np.random.default_rng(0).normal(size=4000).astype(np.float32),
           "empty": np.zeros((0, 3), np.float32), "it": np.int32(7),
           "flag": np.array([True, False])}
  work = tmp_path / "run"
  mngr = checkpoint.manager(work / "checkpoints")
  checkpoint.save(mngr, 64, state, params,
                  {k: meta[k] for k in checkpoint.META_KEYS})
  return work, mngr, state


def test_training_checkpoint_restores_verified(run_dir):
  work, mngr, state = run_dir
  # As orbax does for a Python-float leaf: restored as the template's dtype.
  template = {**state, "w": state["w"].astype(np.float64)}
  got = checkpoint.restore_state(mngr, 64, template)
  assert got["w"].dtype == np.float64
  for k, v in state.items():
    np.testing.assert_array_equal(got[k], v)
  meta = checkpoint.load_policy(work)[2]
  assert meta["env_steps"] == 64 and len(meta["sha256"]["state"]) == 3


def test_flipped_bytes_in_the_state_are_caught(run_dir):
  work, mngr, state = run_dir
  _flip(_largest_file(work / "checkpoints" / "64" / "state"), n=64)
  with pytest.raises(checkpoint.CheckpointError,
                     match="differ from their SHA-256|cannot be restored"):
    checkpoint.restore_state(mngr, 64, state)


def test_broken_orbax_meta(run_dir):
  work, mngr, _ = run_dir
  (work / "checkpoints" / "64" / "meta" / "metadata").write_text("{")
  with pytest.raises(checkpoint.CheckpointError, match="no readable metadata"):
    checkpoint.read_meta(mngr, 64)
  with pytest.raises(checkpoint.CheckpointError, match="no readable metadata"):
    checkpoint.load_policy(work)


def test_resume_of_a_workdir_with_only_a_partial_checkpoint(tmp_path, capsys):
  partial = tmp_path / "checkpoints" / "64.orbax-checkpoint-tmp-1700000000"
  (partial / "state").mkdir(parents=True)
  code = train.run(["--config=smoke", f"--workdir={tmp_path}", "--resume"])
  err = capsys.readouterr().err.strip()
  assert code == 2 and "\n" not in err
  assert "holds no finished checkpoint (only partial ones)" in err
  with pytest.raises(checkpoint.CheckpointError, match="no finished"):
    checkpoint.load_policy(tmp_path)
