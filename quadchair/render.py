"""Headless pictures and videos of the wheelchair (mediapy + MuJoCo renderer).

  python -m quadchair.render --scene stairs --task ascent --png out.png \
      --mp4 out.mp4 --seconds 2

renders the scene to a PNG and a short MP4 of the robot holding its home
posture under PD control (CPU MuJoCo). `MUJOCO_GL` defaults to "egl"; set
"osmesa" where no EGL is available. Set it before mujoco is imported.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # pylint: disable=g-import-not-at-top,wrong-import-position
import math  # pylint: disable=wrong-import-position
import pathlib  # pylint: disable=wrong-import-position
import shutil  # pylint: disable=wrong-import-position

import mediapy  # pylint: disable=wrong-import-position
import mujoco  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position


def use_bundled_ffmpeg() -> None:
  """Points mediapy at imageio-ffmpeg's binary if no system ffmpeg exists."""
  if shutil.which("ffmpeg"):
    return
  try:
    import imageio_ffmpeg  # pylint: disable=import-outside-toplevel
  except ImportError:
    return
  mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


class RenderError(ValueError):
  """A camera or image size the model cannot render; says what to use."""


def check_view(model: mujoco.MjModel, width: int, height: int, camera):
  """One-line errors for a camera the model lacks or an impossible size."""
  names = [model.camera(i).name for i in range(model.ncam)]
  if isinstance(camera, str) and camera not in names:
    raise RenderError(
        f"camera {camera!r} is not in the model: use one of"
        f" {', '.join(names)}"
    )
  max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
  if not (0 < width <= max_w and 0 < height <= max_h):
    raise RenderError(
        f"image size {width}x{height}: width must lie in [1, {max_w}] and"
        f" height in [1, {max_h}] (the model's offscreen buffer)"
    )


class Renderer:
  """Renders MjData frames from a tracking camera, with optional arrows."""

  def __init__(self, model: mujoco.MjModel, width=640, height=480,
               camera="track"):
    check_view(model, width, height, camera)
    self.model = model
    self._renderer = mujoco.Renderer(model, height=height, width=width)
    self._camera = camera
    self._option = mujoco.MjvOption()

  def frame(self, data: mujoco.MjData, arrows=()) -> np.ndarray:
    """One RGB frame; `arrows` = [(start (3,), vector (3,), rgba (4,))]."""
    self._renderer.update_scene(data, camera=self._camera,
                                scene_option=self._option)
    scn = self._renderer.scene
    for start, vec, rgba in arrows:
      if scn.ngeom >= scn.maxgeom:
        break
      length = float(np.linalg.norm(vec))
      if length < 1e-6:
        continue
      g = scn.geoms[scn.ngeom]
      mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3),
                          np.zeros(3), np.zeros(9), np.asarray(rgba, float))
      mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.02,
                           np.asarray(start, float),
                           np.asarray(start, float) + np.asarray(vec, float))
      scn.ngeom += 1
    return self._renderer.render().copy()

  def close(self):
    self._renderer.close()


def hold_home_video(model, seconds=2.0, fps=30, width=640, height=480,
                    camera="track"):
  """Frames of the robot holding the `home` keyframe under PD control."""
  data = mujoco.MjData(model)
  mujoco.mj_resetDataKeyframe(model, data, 0)
  mujoco.mj_forward(model, data)
  renderer = Renderer(model, width, height, camera)
  frames = [renderer.frame(data)]
  steps_per_frame = max(1, int(round(1.0 / (fps * model.opt.timestep))))
  for _ in range(int(seconds * fps)):
    for _ in range(steps_per_frame):
      mujoco.mj_step(model, data)
    frames.append(renderer.frame(data))
  renderer.close()
  return frames


def main(argv=None):
  from quadchair import scene  # pylint: disable=import-outside-toplevel
  from quadchair import stairs  # pylint: disable=import-outside-toplevel

  first, rest = __doc__.split("\n", 1)
  p = argparse.ArgumentParser(
      prog="python -m quadchair.render", description=first, epilog=rest,
      formatter_class=argparse.RawDescriptionHelpFormatter,
      allow_abbrev=False,
  )
  p.add_argument("--scene", default="stairs",
                 help="stairs, flat, l_shaped, domestic, spiral (default:"
                 " stairs)")
  p.add_argument("--task", default="ascent", choices=("ascent", "descent"),
                 help="where the robot stands (default: ascent)")
  p.add_argument("--png", type=pathlib.Path, help="write a still here")
  p.add_argument("--mp4", type=pathlib.Path, help="write a video here")
  p.add_argument("--seconds", type=float, default=2.0,
                 help="video length (default: 2)")
  p.add_argument("--camera", default="track",
                 help="a camera of the model: track, side (default: track)")
  p.add_argument("--width", type=int, default=640, help="(default: 640)")
  p.add_argument("--height", type=int, default=480, help="(default: 480)")
  args = p.parse_args(argv)
  if not args.png and not args.mp4:
    p.error("give --png and/or --mp4")
  if not (math.isfinite(args.seconds) and args.seconds > 0):
    p.exit(2, f"error: --seconds {args.seconds}: must be > 0\n")
  try:
    model, _ = scene.load(args.scene, args.task)
    check_view(model, args.width, args.height, args.camera)
  except (stairs.StairError, scene.ModelError, RenderError) as e:
    p.exit(2, f"error: {e}\n")
  if args.png:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    r = Renderer(model, args.width, args.height, args.camera)
    args.png.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_image(args.png, r.frame(data))
    r.close()
    print(f"wrote {args.png}")
  if args.mp4:
    use_bundled_ffmpeg()
    frames = hold_home_video(model, args.seconds, 30, args.width, args.height,
                             args.camera)
    args.mp4.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(args.mp4, frames, fps=30)
    print(f"wrote {args.mp4} ({len(frames)} frames)")


if __name__ == "__main__":
  main()
