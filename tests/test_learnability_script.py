"""experiments/learnability/learnability.py measures what it says, on tiny
settings.

The script is a measurement tool over the package's own functions: these
tests check that its geometry agrees with env.touching, that its clearance
and budget model respond the way the physics and the curriculum rule must,
and that its rollout records are consistent and repeatable.
"""

from conftest import load_experiment
import numpy as np
import pytest

from quadchair import config
from quadchair import curriculum

learn = load_experiment("learnability/learnability")


@pytest.fixture(scope="module")
def probe():
  return learn.Probe(config.load_preset("ascent"))


def test_clearance_negative_exactly_where_env_touching(probe):
  """The per-geom helper and env.touching agree, touching or not."""
  import mujoco  # pylint: disable=import-outside-toplevel

  m = probe.sim.model
  d = mujoco.MjData(m)
  pose = learn.static_pose(probe, 0.14, 0.0)
  seen = set()
  for x in learn.sweep_xs(probe)[::10]:
    for sink in (0.0, 0.3):  # m; sunk 0.3 m the chair meets the floor
      d.qpos[:] = pose(x)
      d.qpos[2] -= sink
      mujoco.mj_kinematics(m, d)
      hit, c = probe.look(0.14, d)
      assert hit == bool(np.any(c < 0))
      assert not hit or probe.touch_label(c)
      seen.add(hit)
  assert seen == {True, False}


def test_footrest_clearance_lower_on_a_higher_riser(probe):
  """Level trunk in the start stance: 14 cm risers leave less room."""
  xs = learn.sweep_xs(probe)[::3]

  def footrest(riser):
    per_geom = learn.static_sweep(probe, riser, 0.0, xs)["per_geom"]
    return min(v[0] for k, v in per_geom.items()
               if k.startswith("chair_footrest"))

  assert footrest(0.14) < footrest(0.06) - 0.05


def test_episode_records_are_consistent_and_repeatable(probe):
  cfg = probe.cfg
  cell = learn.level_cells(cfg, [7])[0]
  std = float(cfg.ppo.init_noise_std)
  eps = [learn.episode(probe, cell, s, seed, 50)
         for s in (0.0, std) for seed in range(2)]
  for e in eps:
    assert 1 <= e["steps"] <= 50
    assert e["end"] in ("success", "fell", "timeout", "cap")
    assert (e["cause"] is None) == (e["end"] != "fell")
    if e["cause"] == "touch":
      names = {t.split("@")[0] for t in e["touch"]}
      assert names <= set(probe.names)
    assert 0.0 <= e["flight"] <= 1.0
  s = learn.summarize(eps)
  assert s["success"] + s["fell"] + s["timeout"] == pytest.approx(1.0)
  assert s["touch"] + s["tilt"] + s["other"] == pytest.approx(s["fell"])
  again = learn.episode(probe, cell, 0.0, 0, 50)
  assert again["steps"] == eps[0]["steps"]
  assert again["tilt_deg"] == pytest.approx(eps[0]["tilt_deg"])


def _curriculum(**fields):
  cc = config.load_preset("ascent").env.curriculum
  for k, v in fields.items():
    cc[k] = v
  return cc


def test_budget_without_success_never_promotes():
  cc = _curriculum(init_max_level=5)
  n = curriculum.num_levels(cc)
  success = np.zeros((n, 2), bool)
  length = np.full((n, 2), 10, np.int32)
  levels = learn.budget(cc, success, length, 300, 16)
  assert levels.shape == (300, 16)
  assert levels.max() <= cc.init_max_level
  assert np.all(np.diff(levels, axis=0) <= 0)


def test_budget_with_every_success_reaches_the_top():
  cc = _curriculum()
  n = curriculum.num_levels(cc)
  success = np.ones((n, 1), bool)
  length = np.ones((n, 1), np.int32)
  levels = learn.budget(cc, success, length, 4 * n * cc.window, 16)
  s = learn.budget_summary(levels, n)
  assert s["top_final"] == 1.0
  assert 0.0 < s["half_at_top"] < 1.0
  assert sum(s["at_mark"]["100%"]) == pytest.approx(1.0)
