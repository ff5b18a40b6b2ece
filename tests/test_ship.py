"""experiments/ship.py's reading of where a fine-tuned policy started and
of its evaluation overrides."""

import argparse

import pytest

from conftest import load_experiment

ship = load_experiment("ship")


def test_a_fine_tune_names_the_policy_and_steps_it_started_from(zero_policy):
  assert ship._started_from({}) is None  # a run from scratch
  kept = {"path": "models/policies/ascent", "env_steps": 10_649_600}
  assert ship._started_from({"init_from": kept}) == kept
  # An older checkpoint kept only the path: the steps are read from there.
  assert ship._started_from({"init_from": str(zero_policy)}) == {
      "path": str(zero_policy), "env_steps": 0}
  gone = ship._started_from({"init_from": "no/such/policy"})
  assert gone == {"path": "no/such/policy", "env_steps": None}
  assert ship._steps(None) == "an unrecorded number of"
  assert ship._steps(1234567) == "1,234,567"


def test_the_card_names_only_the_overrides_the_policy_was_not_trained_with():
  env = {"chair": {"recline": 0.2, "tilt_leveling": True,
                   "suspension": {"skyhook": 200.0}}}
  extra = (("chair.recline", "0.2"), ("chair.tilt_leveling", "True"),
           ("chair.suspension.skyhook", "300"), ("chair.tilt_skyhook", "1000"))
  assert ship._untrained(env, extra) == [("chair.suspension.skyhook", "300"),
                                         ("chair.tilt_skyhook", "1000")]


def test_a_task_override_replaces_the_shared_one_for_that_task_only():
  given = [ship._override(t) for t in (
      "descent:chair.suspension.skyhook=200", "chair.recline=0.2",
      "chair.suspension.skyhook=300")]
  assert ship.task_overrides(given, "ascent") == (
      ("chair.recline", "0.2"), ("chair.suspension.skyhook", "300"))
  assert ship.task_overrides(given, "descent") == (
      ("chair.recline", "0.2"), ("chair.suspension.skyhook", "200"))
  for bad in ("stairs:chair.recline=0.2", "chair.recline", "descent:=1"):
    with pytest.raises(argparse.ArgumentTypeError, match="KEY=VALUE|task"):
      ship._override(bad)


def test_a_shipped_policy_is_replaced_only_with_force(zero_policy):
  # models/policies/ascent is shipped in the repository.
  with pytest.raises(ship.ShipError, match="pass --force") as e:
    ship.check_targets([f"ascent={zero_policy}"], force=False)
  assert "\n" not in str(e.value)
  ship.check_targets([f"ascent={zero_policy}"], force=True)
  with pytest.raises(ship.ShipError, match="TASK=WORKDIR"):
    ship.check_targets([f"stairs={zero_policy}"], force=True)
  with pytest.raises(ship.checkpoint.CheckpointError, match="does not exist"):
    ship.check_targets(["ascent=no/such/run"], force=True)


def test_staircase_cells_come_only_from_the_same_policys_grid(zero_policy,
                                                              tmp_path):
  sha = ship.checkpoint.fingerprint(
      ship.checkpoint.load_policy(zero_policy)[1])
  cells = tmp_path / "cells"
  cells.mkdir()

  def cell(name, digest, success):
    key = {"policy_sha256": digest, "card_settings": [],
           "cell": {"task": "ascent", "stairs": name}}
    (cells / f"{name}_{digest[:4]}.json").write_text(ship.json.dumps(
        {"cell_key": key, "success_rate": success, "rows": [1, 2]}))

  names = ship.stairs.EVALUATION_SET
  for name in names[:-1]:
    cell(name, sha, 1.0)
    cell(name, "0" * 64, 0.0)  # another policy's cells are not its own
  with pytest.raises(ship.ShipError, match=f"on {names[-1]}: run the grid"):
    ship.grid_staircases(tmp_path, "ascent", zero_policy, ())
  cell(names[-1], sha, 0.5)
  got = ship.grid_staircases(tmp_path, "ascent", zero_policy, ())
  assert list(got) == list(names)
  assert [r["success_rate"] for r in got.values()] == [1.0] * 6 + [0.5]
  assert "rows" not in got[names[0]] and "cell_key" not in got[names[0]]
  # Cells made with other card settings are another system.
  with pytest.raises(ship.ShipError, match="no finished cell"):
    ship.grid_staircases(tmp_path, "ascent", zero_policy,
                         (("chair.recline", "0.2"),))
