"""The shipped policies (issue 15.6): they load, and they still climb.

`experiments/ship.py` evaluates each policy under models/policies/ and
names in its eval.json the highest riser whose first few seeded episodes
all reached the goal. The evaluator is deterministic for a seed, so CI
replays those episodes in C MuJoCo and asserts each reaches the goal: a
change to the physics, the control code or the exported files that breaks
a shipped policy fails here.
"""

import json
import pathlib

import pytest

from quadchair import checkpoint
from quadchair import evaluate

POLICIES = pathlib.Path(__file__).resolve().parent.parent / "models/policies"
TASKS = ("ascent", "descent")


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_shipped_policy_reaches_the_goal(task):
  path = POLICIES / task
  assert (path / "README.md").is_file(), f"{path}: no shipped policy"
  _, _, meta = checkpoint.load_policy(path)  # verifies the digests
  assert meta["config"]["env"]["task"] == task
  card = json.loads((path / "eval.json").read_text())
  cell = card["ci"]
  assert cell is not None, f"{task}: the card shows no riser it climbs"
  extra = tuple(tuple(kv) for kv in card.get("eval_override", []))
  scenario = evaluate.Scenario(task=task, riser=cell["riser"], extra=extra)
  rows, _ = evaluate.run_episodes(path, scenario, len(cell["seeds"]),
                                  workers=1, seed=cell["seeds"][0],
                                  progress=False)
  outcomes = [(r["seed"], r["success"], r["fall"], r["timeout"])
              for r in rows]
  assert all(r["success"] for r in rows), outcomes
  recorded = card["risers"][str(cell["riser"])]["successes"]
  assert [bool(r["success"]) for r in rows] == recorded[:len(rows)]
