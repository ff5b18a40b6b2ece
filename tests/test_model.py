"""The MJCF of the wheelchair and its staircases (issue 2)."""

import mujoco
from mujoco import mjx
import numpy as np
import pytest

from quadchair import constants
from quadchair import scene
from quadchair import stairs

G = 9.81


def _warnings(data):
  return {i: int(w.number) for i, w in enumerate(data.warning) if w.number}


def _home(model):
  data = mujoco.MjData(model)
  mujoco.mj_resetDataKeyframe(model, data, 0)
  mujoco.mj_forward(model, data)
  return data


def _contact_force_z(model, data):
  """Total vertical contact force on the robot (N)."""
  trunk = model.body(constants.ROOT_BODY).id
  f = np.zeros(6)
  total = 0.0
  for i in range(data.ncon):
    c = data.contact[i]
    mujoco.mj_contactForce(model, data, i, f)
    on_geom2 = (f[:3] @ c.frame.reshape(3, 3))[2]  # force on geom2, world z
    robot2 = model.body_rootid[model.geom_bodyid[c.geom2]] == trunk
    total += on_geom2 if robot2 else -on_geom2
  return total


@pytest.mark.parametrize(
    "path", [constants.ROBOT_XML, constants.SCENE_STAIRS_XML]
)
def test_xml_files_load_in_mujoco_and_mjx(path):
  model = scene.load_model_file(path)
  mjx.put_model(model)
  assert model.nu == 28 and model.nv == 34


def test_committed_scene_equals_generator():
  xml = stairs.to_mjcf(stairs.build(stairs.scene_spec("stairs")), "stairs")
  assert constants.SCENE_STAIRS_XML.read_text() == xml, (
      "regenerate: python -m quadchair.stairs --scene stairs --out"
      " models/quadchair/scene_stairs.xml"
  )


def test_robot_mass_and_passenger():
  model = scene.load_model_file(constants.ROBOT_XML)
  trunk = model.body(constants.ROOT_BODY).id
  passenger = model.body(constants.PASSENGER_BODY).id
  total = model.body_subtreemass[trunk]
  p = model.body_mass[passenger]
  assert p == pytest.approx(constants.PASSENGER_MASS_MODEL, abs=0.05)
  assert total - p == pytest.approx(constants.ROBOT_MASS, abs=1.0)
  # Paper/reference masses per part.
  for name, mass in [("trunk", 30), ("FL_hip", 1), ("FL_lower", 0.9),
                     ("FL_toe", 0.1), ("FL_wheel", 1), ("chair_seat", 3),
                     ("chair_back", 2), ("chair_footrest", 1)]:
    assert model.body_mass[model.body(name).id] == pytest.approx(mass)
  upper = sum(model.body_mass[model.body(f"FL_upper{i}").id] for i in (1, 2))
  assert upper == pytest.approx(2.0)
  chair = sum(
      model.body_mass[model.body(n).id]
      for n in ("chair_arm", "chair_slider", "chair_yaw", "chair_seat",
                "chair_back", "chair_footrest", "chair_armrest_left",
                "chair_armrest_right")
  )
  assert chair == pytest.approx(10.0)


@pytest.mark.parametrize("name", sorted(stairs.SCENES))
@pytest.mark.parametrize("task", ["ascent", "descent"])
def test_every_scene_simulates_2s_without_warnings(name, task):
  model, _ = scene.load(name, task)
  data = _home(model)
  for _ in range(int(2.0 / model.opt.timestep)):
    mujoco.mj_step(model, data)
  assert not _warnings(data), _warnings(data)
  assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


@pytest.mark.parametrize(
    "where, task", [("flat floor", "ascent"), ("upper landing", "descent")]
)
def test_home_holds_trunk_height_with_57kg(where, task):
  model, _ = scene.load("stairs", task)
  data = _home(model)
  z0 = data.qpos[2]
  heights = []
  for _ in range(int(2.0 / model.opt.timestep)):
    mujoco.mj_step(model, data)
    heights.append(data.qpos[2])
  heights = np.array(heights)
  assert np.max(np.abs(heights - z0)) < 0.02, where
  # And it stands still at the end (no hopping or rocking).
  assert np.ptp(heights[-100:]) < 0.002


def test_passenger_mass_changes_weight_cpu():
  model, built = scene.load("flat", "ascent")
  ids = scene.Ids.resolve(model, built)
  weights = {}
  for mass in (10.0, 57.0):
    scene.set_passenger_mass(model, ids, mass)
    data = _home(model)
    for _ in range(400):
      mujoco.mj_step(model, data)
    weights[mass] = _contact_force_z(model, data)
    expected = (constants.ROBOT_MASS + mass) * G
    assert weights[mass] == pytest.approx(expected, rel=0.02)
  assert weights[57.0] - weights[10.0] == pytest.approx(47 * G, rel=0.05)


def test_scene_heights_and_goal_match_request():
  spec = stairs.StairSpec(riser=0.15, tread=0.28, num_steps=7, floor_length=5.0)
  model, built = scene.load(spec, "ascent")
  data = _home(model)
  for k, box in enumerate(built.solid_boxes):
    g = model.geom(box.name).id
    top = data.geom_xpos[g][2] + model.geom_size[g][2]
    assert top == pytest.approx(box.level * 0.15, abs=1e-6), k
  goal = model.body(constants.GOAL_BODY).id
  assert data.xpos[goal][:2] == pytest.approx(built.goals["ascent"].center)
  # Moving the risers at run time (mocap) moves the tops accordingly.
  ids = scene.Ids.resolve(model, built)
  data.mocap_pos[ids.box_mocap] = np.asarray(scene.box_centers(built, 0.05))
  mujoco.mj_kinematics(model, data)
  for box in built.solid_boxes:
    g = model.geom(box.name).id
    top = data.geom_xpos[g][2] + model.geom_size[g][2]
    assert top == pytest.approx(box.level * 0.05, abs=1e-6)
  assert built.surface_height(0.5 * 0.28, 0.0, 0.05) == pytest.approx(0.05)


@pytest.mark.slow
def test_mjx_and_mujoco_agree_for_20_steps():
  """Same state, same controls: MJX (float32) tracks C MuJoCo (float64).

  Tolerance: 1 mm in position and 5 mrad in joint angles after 20 steps
  (0.1 s) of contact-rich stance: float32 rounding amplified by stiff
  contacts, far below anything that changes the gait.
  """
  import jax  # pylint: disable=import-outside-toplevel

  model, _ = scene.load("stairs", "ascent")
  data = _home(model)
  data.ctrl[:] += 0.05 * np.sin(np.arange(model.nu))  # exercise actuators
  mx = mjx.put_model(model)
  dx = mjx.put_data(model, data)
  step = jax.jit(mjx.step)
  for _ in range(20):
    dx = step(mx, dx)
    mujoco.mj_step(model, data)
  assert np.abs(np.asarray(dx.qpos[:3]) - data.qpos[:3]).max() < 1e-3
  assert np.abs(np.asarray(dx.qpos[7:]) - data.qpos[7:]).max() < 5e-3


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(riser=-0.1), "negative"),
        (dict(num_steps=0), "at least 1 riser"),
        (dict(tread=0.05), "shorter than a toe"),
        (dict(width=0.3), "narrower than the robot"),
        (dict(kind="helix"), "unknown staircase kind"),
        (dict(riser=float("nan")), "riser=nan: must be a finite number"),
        (dict(tread=float("nan")), "tread=nan: must be a finite number"),
        (dict(width=float("inf")), "width=inf: must be a finite number"),
        (dict(num_steps=3.5), "num_steps=3.5: must be a whole number"),
        (dict(first_flight=True), "first_flight=True: must be a whole"),
    ],
)
def test_impossible_staircases_fail_in_one_line(kw, message):
  with pytest.raises(stairs.StairError, match=message) as e:
    stairs.StairSpec(**kw)
  assert "\n" not in str(e.value)


def test_unknown_scene_name():
  with pytest.raises(stairs.StairError, match="unknown scene 'atrium'"):
    stairs.scene_spec("atrium")


def test_broken_model_file_is_one_line_error(tmp_path):
  bad = tmp_path / "bad.xml"
  bad.write_text("<mujoco><worldbody><geom type='sphere'/></worldbody>")
  with pytest.raises(scene.ModelError, match="bad.xml does not load"):
    scene.load_model_file(bad)
  with pytest.raises(scene.ModelError, match="does not exist"):
    scene.load_model_file(tmp_path / "missing.xml")


def test_render_png(tmp_path):
  from quadchair import render  # pylint: disable=import-outside-toplevel

  out = tmp_path / "scene.png"
  render.main(["--scene", "flat", "--png", str(out), "--width", "160",
               "--height", "120"])
  import mediapy  # pylint: disable=import-outside-toplevel

  image = mediapy.read_image(out)
  assert image.shape == (120, 160, 3) and image.std() > 5
