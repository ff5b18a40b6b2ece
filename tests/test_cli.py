"""Every command line end to end on the zero policy, and its help (issue 16).

Each success path runs once and reads back what it wrote; help and parsing
follow the habits of the field: `python -m quadchair.X` as prog, defaults
shown, abbreviated flags refused, a console script per CLI.
"""

import importlib
import json
import subprocess
import sys
import tomllib

import jax
import mujoco
import numpy as np
import pytest

from conftest import strict_json
from quadchair import checkpoint
from quadchair import constants
from quadchair import evaluate
from quadchair import export
from quadchair import render
from quadchair import stairs
from quadchair import train

CLIS = ("train", "evaluate", "export", "render", "stairs", "trip")


def _read_video(path) -> np.ndarray:
  """Frames (n, h, w, 3) of an MP4.

  Not mediapy.read_video: it passes -vsync, which the bundled ffmpeg 9 no
  longer takes.
  """
  import imageio_ffmpeg  # pylint: disable=import-outside-toplevel

  reader = imageio_ffmpeg.read_frames(str(path))
  w, h = next(reader)["size"]
  return np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3)
                   for f in reader])


def _leaves(path):
  _, params, meta = checkpoint.load_policy(path)
  return jax.tree_util.tree_leaves(params), meta


# ------------------------------------------------------------ success paths


@pytest.mark.slow
def test_export_of_a_training_run(straight, tmp_path, capsys):
  out = tmp_path / "policy"
  assert export.main([str(straight), str(out)]) == 0
  assert f"to {out}" in capsys.readouterr().out
  got, meta = _leaves(out)
  want, meta_run = _leaves(straight)
  assert meta["env_steps"] == meta_run["env_steps"] > 0
  assert sorted(p.name for p in out.iterdir()) == ["meta.json", "params"]
  assert len(got) == len(want) == len(meta["sha256"]["policy"])
  for a, b in zip(got, want):
    np.testing.assert_array_equal(a, b)


def test_stairs_writes_a_scene_that_loads(tmp_path, monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)  # the README's relative --out
  stairs.main(["--scene", "l_shaped", "--out", "l.xml"])
  assert "wrote l.xml" in capsys.readouterr().out
  model = mujoco.MjModel.from_xml_path(str(tmp_path / "l.xml"))
  built = stairs.build(stairs.scene_spec("l_shaped"))
  names = {model.geom(i).name for i in range(model.ngeom)}
  assert {b.name for b in built.boxes} <= names
  assert model.nu == 28  # the robot came in through the include
  assert list(tmp_path.iterdir()) == [tmp_path / "l.xml"]  # no temp file


@pytest.mark.parametrize("argv, message", [
    (["--out", "nodir/a.xml"], "folder nodir does not exist"),
    (["--scene", "atrium", "--out", "a.xml"], "unknown scene 'atrium'"),
])
def test_stairs_bad_input_is_one_line(tmp_path, monkeypatch, capsys, argv,
                                      message):
  monkeypatch.chdir(tmp_path)
  with pytest.raises(SystemExit) as e:
    stairs.main(argv)
  err = capsys.readouterr().err.strip()
  assert e.value.code == 2 and message in err and "\n" not in err, err
  assert not list(tmp_path.iterdir())


def test_render_mp4(tmp_path, capsys):
  out = tmp_path / "v.mp4"
  render.main(["--scene", "flat", "--mp4", str(out), "--seconds", "0.2",
               "--width", "160", "--height", "120", "--camera", "side"])
  assert f"wrote {out} (7 frames)" in capsys.readouterr().out
  video = _read_video(out)
  assert video.shape == (7, 120, 160, 3) and video.std() > 5


@pytest.mark.parametrize("argv, message", [
    (["--camera", "nope"], "camera 'nope' is not in the model: use one of"
     " track, side"),
    (["--width", "-5"], "image size -5x480"),
    (["--height", "5000"], "image size 640x5000"),
    (["--seconds", "0", "--mp4", "x.mp4"], "--seconds 0.0: must be > 0"),
])
def test_render_bad_input_is_one_line(tmp_path, capsys, argv, message):
  with pytest.raises(SystemExit) as e:
    render.main(["--scene", "flat", "--png", str(tmp_path / "a.png"), *argv])
  err = capsys.readouterr().err.strip()
  assert e.value.code == 2 and message in err and "\n" not in err, err
  assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_evaluate_end_to_end(zero_policy, tmp_path, capsys):
  """--out, --csv, --video and --mjx-episodes; the task from the checkpoint."""
  out, rows_csv, video = (tmp_path / n for n in ("r.json", "e.csv", "v.mp4"))
  code = evaluate.run([str(zero_policy), "--episodes", "2", "--out", str(out),
                       "--csv", str(rows_csv), "--video", str(video),
                       "--mjx-episodes", "2", "--no-progress",
                       "--config.episode_length_s=0.5",
                       "--config.arrival.hold_s=0.1"])
  text = capsys.readouterr().out
  assert code == 0
  report = strict_json(out.read_text())
  assert report["episodes"] == 2 and report["seeds"] == [0, 1]
  assert report["scenario"]["task"] == "ascent"
  lines = rows_csv.read_text().splitlines()
  assert len(lines) == 3 and lines[0].startswith("seed,")
  assert [int(l.split(",")[0]) for l in lines[1:]] == [0, 1]
  timeouts = sum(l.split(",")[lines[0].split(",").index("timeout")] == "True"
                 for l in lines[1:])
  assert timeouts == report["timeouts"]
  for key in ("mjx_vs_cpu", "variant_vs_cpu"):  # full model, variant
    gap = report[key]
    assert gap["episodes"] == 2 and 0 <= gap["mjx_success"] <= 1
    assert gap["cpu_success"] == report["success_rate"]
  assert "MJX vs CPU success (2 episodes)" in text
  assert "MJX training variant vs CPU success (2 episodes)" in text
  frames = _read_video(video)
  # 0.5 s at 50 Hz decisions, one frame every second decision.
  assert frames.shape == (12, 480, 640, 3)
  assert f"wrote {video} (12 frames" in text


def test_evaluate_print_config(zero_policy, capsys):
  code = evaluate.run([str(zero_policy), "--riser", "0.05",
                       "--config.episode_length_s=2", "--print-config"])
  cfg = json.loads(capsys.readouterr().out)
  assert code == 0 and cfg["task"] == "ascent"
  assert cfg["curriculum"]["kick_max"] == 0.05
  assert cfg["episode_length_s"] == 2.0 and not cfg["curriculum"]["enabled"]


# --------------------------------------------------------- help and parsing


def _help(name, capsys):
  main = {"train": train.parse_args, "evaluate": evaluate.run}.get(
      name, importlib.import_module(f"quadchair.{name}").main)
  with pytest.raises(SystemExit) as e:
    main(["--help"])
  assert e.value.code == 0
  return capsys.readouterr().out


@pytest.mark.parametrize("name", CLIS)
def test_help_names_the_module(name, capsys):
  assert _help(name, capsys).startswith(f"usage: python -m quadchair.{name}")


def test_every_evaluate_flag_has_help_and_shows_its_default():
  parser = evaluate._parser()  # pylint: disable=protected-access
  text = " ".join(parser.format_help().split())
  actions = [a for a in parser._actions if a.dest != "help"]  # pylint: disable=protected-access
  assert len(actions) >= 19
  for action in actions:
    assert action.help, action.dest
    shown = action.default is None or action.default is False
    assert shown or f"(default: {action.default})" in text, action.dest
  for flag, default in (("--episodes", 100), ("--workers", 1), ("--seed", 0),
                        ("--mjx-episodes", 0)):
    assert f"(default: {default})" in text.split(flag)[2][:200], flag


@pytest.mark.parametrize("name, argv, flag", [
    ("train", ["--conf=smoke"], "--conf=smoke"),
    ("evaluate", ["CK", "--ep", "3"], "--ep"),
    ("export", ["A", "B", "--for"], "--for"),
    ("render", ["--png", "x.png", "--sce", "flat"], "--sce"),
    ("stairs", ["--out", "x.xml", "--sce", "flat"], "--sce"),
    ("trip", ["--task", "ascent", "--policy", "P", "--out", "O", "--no-vid"],
     "--no-vid"),
])
def test_abbreviated_flags_are_refused(name, argv, flag, tmp_path,
                                       monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)
  main = {"train": train.run, "evaluate": evaluate.run}.get(
      name, importlib.import_module(f"quadchair.{name}").main)
  try:
    code = main(argv)
  except SystemExit as e:
    code = e.code
  err = capsys.readouterr().err
  assert code == 2 and flag in err, err
  assert "unknown argument" in err or "unrecognized arguments" in err, err
  assert not list(tmp_path.iterdir())


def test_a_console_script_for_every_cli():
  with open(constants.REPO_ROOT / "pyproject.toml", "rb") as f:
    scripts = tomllib.load(f)["project"]["scripts"]
  assert sorted(scripts) == sorted(f"quadchair-{n}" for n in CLIS)
  for target in scripts.values():
    module, func = target.split(":")
    assert callable(getattr(importlib.import_module(module), func)), target


@pytest.mark.parametrize("name", ["train", "trip"])
def test_help_prints_no_import_noise(name):
  proc = subprocess.run([sys.executable, "-m", f"quadchair.{name}", "--help"],
                        capture_output=True, text=True, timeout=120,
                        check=True, cwd=constants.REPO_ROOT)
  assert "warp" not in proc.stdout + proc.stderr
  assert proc.stdout.startswith(f"usage: python -m quadchair.{name}")


def test_train_print_config_is_pure_json():
  proc = subprocess.run([sys.executable, "-m", "quadchair.train",
                         "--config=smoke", "--print-config"],
                        capture_output=True, text=True, timeout=120,
                        check=True, cwd=constants.REPO_ROOT)
  assert json.loads(proc.stdout)["name"] == "smoke"
