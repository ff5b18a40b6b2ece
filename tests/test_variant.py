"""The training variant (quadchair.variant): derived from the one MJCF.

It follows an edit of the MJCF; loads and simulates warning-free; poses,
contact parameters and PD targets match the full model's where the variant
keeps the joint; a step in either backend keeps the env's full-model shapes.
"""

import warnings

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

from quadchair import chair
from quadchair import config as config_lib
from quadchair import constants
from quadchair import env as env_lib
from quadchair import scene
from quadchair import variant

TASKS = ("ascent", "descent")


def small_config(backend="mujoco", task="ascent"):
  c = env_lib.default_config(task)
  c.backend = backend
  c.mujoco_threads = 1
  c.physics_model = "training"
  c.lidar.num_azimuth = 2
  c.lidar.layers_deg = (0.0,)
  return c


def models(task="ascent", robot_xml=constants.ROBOT_XML):
  """(full, variant, layout, held) for the default chair config."""
  cc = chair.default_config()
  full, _ = scene.load("stairs", task, robot_xml, sensors="toe")
  model, layout = variant.load("stairs", task, cc, robot_xml=robot_xml)
  held = variant.held_joints(cc, task == "descent", variant.start_pose(full))
  return full, model, layout, held


def test_held_joints_follow_the_chair_rule_and_the_start():
  cc = chair.default_config()
  full, _ = scene.load("stairs", "descent", sensors="toe")
  start = variant.start_pose(full)
  held = variant.held_joints(cc, True, start)
  assert set(held) == {"chair_seat_tilt", "chair_back", "chair_footrest",
                       "chair_armrest_left", "chair_armrest_right"}
  ascent, _ = scene.load("stairs", "ascent", sensors="toe")
  start_up = variant.start_pose(ascent)
  assert variant.held_joints(cc, False, start_up) == held
  start["chair_back"] = 0.1  # a joint starting off its target: simulated
  assert "chair_back" not in variant.held_joints(cc, True, start)
  start["chair_back"] = 0.0
  cc.recline = 0.2  # reclined while walking, from a level start: simulated
  assert "chair_seat_tilt" not in variant.held_joints(cc, True, start)
  reclined = {**start, "chair_seat_tilt": -0.2}
  assert variant.held_joints(cc, True, reclined)["chair_seat_tilt"] == (
      pytest.approx(-0.2))
  cc.tilt_leveling = True  # the tilt follows the trunk pitch: simulated
  assert "chair_seat_tilt" not in variant.held_joints(cc, True, reclined)


def test_a_changed_mjcf_changes_both_models(tmp_path):
  xml = constants.ROBOT_XML.read_text()
  edited = xml.replace('<body name="FL_toe" pos="0 0.016 -0.4">',
                       '<body name="FL_toe" pos="0 0.016 -0.43">')
  edited = edited.replace('<geom type="sphere" size="0.048"',
                          '<geom type="sphere" size="0.055"')
  assert edited.count('pos="0 0.016 -0.43"') == 1 and "0.055" in edited
  path = tmp_path / constants.ROBOT_XML.name
  path.write_text(edited)
  full, model, _, _ = models(robot_xml=path)
  toe, geom = full.body("FL_toe").id, full.geom("FL_toe").id
  for m in (full, model):
    assert m.body_pos[toe][2] == pytest.approx(-0.43)
    assert m.geom_size[geom][0] == pytest.approx(0.055)
  base_full, base, _, _ = models()
  assert base.body_pos[toe][2] == base_full.body_pos[toe][2] == -0.4


@pytest.mark.parametrize("task", TASKS)
def test_variant_loads_and_holds_its_stance_without_warnings(task):
  with warnings.catch_warnings():
    warnings.simplefilter("error")
    full, model, layout, _ = models(task)
  d = mujoco.MjData(model)
  mujoco.mj_resetDataKeyframe(model, d, 0)
  mujoco.mj_step(model, d, 400)  # 2 s holding the home stance
  assert not any(w.number for w in d.warning)
  assert np.all(np.isfinite(d.qpos))
  toe_z = d.xpos[[model.body(n).id for n in constants.TOE_GEOMS], 2]
  assert np.all(toe_z > 0.03)  # standing on its toes (radius 0.048 m)
  assert model.nv < full.nv and model.nu < full.nu
  assert model.nbody == full.nbody and model.ngeom == full.ngeom
  assert layout.full_nq == full.nq and layout.full_nv == full.nv


@pytest.mark.parametrize("task", TASKS)
def test_poses_match_the_full_model_with_held_joints_at_their_values(task):
  full, model, layout, held = models(task)
  rng = np.random.default_rng(0)
  q = full.key_qpos[0] + np.r_[np.zeros(7), rng.normal(0, 0.2, full.nq - 7)]
  df, dv = mujoco.MjData(full), mujoco.MjData(model)
  dv.qpos[:] = layout.to_variant_qpos(q)
  df.qpos[:] = layout.to_full_qpos(dv.qpos)
  for name, value in held.items():
    assert df.qpos[full.joint(name).qposadr[0]] == pytest.approx(value)
  mujoco.mj_kinematics(full, df)
  mujoco.mj_kinematics(model, dv)
  np.testing.assert_allclose(dv.xpos, df.xpos, atol=1e-12)
  np.testing.assert_allclose(dv.geom_xmat, df.geom_xmat, atol=1e-12)
  np.testing.assert_allclose(model.body_mass, full.body_mass)


def test_only_colliders_collide_with_the_full_models_parameters():
  full, model, _, _ = models()
  colliders = {full.geom(n).id for n in variant.COLLIDERS}
  assert not np.any(model.geom_contype | model.geom_conaffinity)
  paired = set(model.pair_geom1) | set(model.pair_geom2)
  scene_body = (model.body_mocapid >= 0) | (np.arange(model.nbody) == 0)
  assert {g for g in paired if not scene_body[model.geom_bodyid[g]]} == (
      colliders)
  d_full, d_var = mujoco.MjData(full), mujoco.MjData(model)
  for m, d in ((full, d_full), (model, d_var)):
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[2] -= 0.01  # toes 1 cm into the floor
    mujoco.mj_forward(m, d)
  assert d_full.ncon == d_var.ncon == 4
  for a, b in zip(d_full.contact, d_var.contact):
    for f in ("geom", "dist", "friction", "solref", "solimp", "dim", "mu"):
      np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_a_policy_action_sets_the_same_pd_targets():
  c = small_config()
  env = env_lib.StairEnv(c)
  full, model = env.mj_model, env.physics.mj_model
  _, _, layout, held = models()
  state = env.reset(jax.random.PRNGKey(0))
  action = jax.random.uniform(jax.random.PRNGKey(1), (env.action_size,),
                              minval=-1.0, maxval=1.0)
  data = state.pipeline_state
  ctrl, _ = env.control(state.info, data.xpos[env.ids.trunk],
                        data.xmat[env.ids.trunk], action,
                        chair.feedback(data, env.chair_plant))
  ctrl = np.asarray(ctrl)
  sim_ctrl = layout.to_variant_ctrl(ctrl)
  for i in range(model.nu):
    a = full.actuator(model.actuator(i).name).id
    assert sim_ctrl[i] == ctrl[a]
    for f in ("actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange",
              "actuator_forcerange"):
      np.testing.assert_array_equal(getattr(model, f)[i], getattr(full, f)[a])
  for name, value in held.items():  # welded where their actuators hold them
    assert ctrl[full.actuator(name).id] == pytest.approx(value, abs=1e-7)


@pytest.mark.parametrize("backend", ("mujoco", "mjx"))
def test_one_env_step_keeps_the_full_model_shapes(backend):
  env = env_lib.StairEnv(small_config(backend))
  full = env.mj_model
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))
  out = jax.jit(env.step)(state, jp.zeros(env.action_size))
  d = out.pipeline_state
  assert d.qpos.shape == (full.nq,) and d.qvel.shape == (full.nv,)
  assert d.xpos.shape == (full.nbody, 3)
  assert d.xmat.shape == (full.nbody, 3, 3)
  assert d.geom_xpos.shape == (full.ngeom, 3)
  assert d.geom_xmat.shape == (full.ngeom, 3, 3)
  for leaf in jax.tree_util.tree_leaves(out.obs) + [d.qpos, d.qvel]:
    assert np.all(np.isfinite(np.asarray(leaf)))
  for name in ("chair_back", "chair_footrest"):  # welded at 0
    joint = full.joint(name)
    assert float(d.qpos[joint.qposadr[0]]) == 0.0
    assert float(d.qvel[joint.dofadr[0]]) == 0.0
  moved = np.abs(np.asarray(d.qpos) - np.asarray(state.pipeline_state.qpos))
  assert moved.max() > 1e-4  # it did simulate


def test_bad_physics_model_gets_one_line():
  c = config_lib.load_preset("smoke")
  bad = config_lib.apply_overrides(c, [("env.physics_model", "fast")])
  with pytest.raises(config_lib.ConfigError, match="physics_model") as e:
    config_lib.validate(bad, 1)
  assert len(str(e.value).splitlines()) == 1
