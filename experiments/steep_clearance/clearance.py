"""What the chair needs to clear a steep flight: clearance by posture.

  python experiments/steep_clearance/clearance.py [--scenes steep_20,...]
      [--postures "NAME;..."] [--json OUT] [--figure OUT.png]

No policy: the robot is posed with MuJoCo kinematics (`mj_kinematics`,
the positions `mj_forward` computes, on the model quadchair's own scene
builder makes for the shipped ascent policy's config,
models/policies/ascent/meta.json, as the evaluator loads it) along the
approach and the first metres of the climb, and the touch check's own
sample spheres (quadchair.touch, the evaluator's Judge.body_samples) are
measured against the stair boxes and the floor. The legs keep the
keyframe's stance: they are not sampled.

Pose model, quasi-static: the front toes stand at plan x (swept 1 cm at a
time from 0.6 m before the first riser to 1.6 m past it) on the treads,
or rolling over a nosing within a toe radius of it; the rear toes stand on
the surface 0.65 m (the TG stance's toe spacing) behind along the trunk,
which sets the trunk pitch (0 on the floor, the flight's pitch once all
four are on it); the trunk sits the stance depth (`env.stance_depth`)
above the toes. Two things of a trot are added: the stance feet swept back
under the trunk (`LEANS`: the trunk ahead of its stance by up to 10 cm, as
in the recorded episode where the front toes stall at the first riser) and
the trot's pitching (`JITTER_DEG`), which the arm (on the low-passed
pitch) does not follow and the seat tilt does. The chair takes its
levelling rule's target (quadchair.chair.targets, the arm where it is
sent), the seat's slides their set place (mid stroke, or a posture's).

A posture is config overrides on the card's env (the seat's recline, the
stance depth), the footrest joint (the passenger's shins and feet turning
with it or not) and the seat slides' places. Output: per
scene and posture the least clearance (signed distance minus the sample's
radius, m; negative is a touch) of each part (footrest, passenger feet,
shins, the rest of the passenger, seat and backrest, trunk), where it is
least (the front toes' x from the first riser) and the nominal pose's (no
lean, no jitter) value, printed as a Markdown table; the figure plots the
least clearance along the climb for the key postures on steep_20.
"""

import argparse
import dataclasses
import json
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
# The imports below need the repository root on the path first.
# pylint: disable=wrong-import-position

import mujoco
import numpy as np

from quadchair import chair
from quadchair import constants
from quadchair import control
from quadchair import env as env_lib
from quadchair import evaluate
from quadchair import stairs
from quadchair import suspension
from quadchair import touch

CARD = constants.REPO_ROOT / "models" / "policies" / "ascent"
SWEEP = np.arange(-0.6, 1.6 + 1e-9, 0.01)  # m, front toes from the riser
LEANS = (0.0, 0.05, 0.10)  # m, trunk ahead of its stance feet
JITTER_DEG = (-3.0, 0.0, 3.0)  # deg, the trot's pitching about the pose
TOE_RADIUS = stairs.TOE_RADIUS  # m
MARGIN = 0.03  # m, the clearance a posture must keep to count as clearing
KNEE = np.array([0.50, 0.0, 0.09])  # m, passenger frame (y per leg)
PARTS = ("footrest", "feet", "shins", "passenger", "seat", "trunk")


@dataclasses.dataclass(frozen=True)
class Posture:
  """A chair posture: env overrides and the seat slides' places (m)."""

  name: str
  overrides: tuple = ()  # (dotted key under env, value) pairs
  fore_aft: float = 0.0  # m, the seat's fore-aft slide; + forwards
  drop: float = 0.0  # m, the seat's vertical slide below mid stroke
  # rad, the footrest joint (negative raises it forwards, positive folds
  # it back under the seat); `legs_follow`: the passenger's shins and feet
  # turn with it about the knees (in the MJCF they are fixed to the seat).
  footrest: float = 0.0
  legs_follow: bool = False


def _recline(r):
  return (("chair.recline", r),)


# The candidate (README): the seat's springs resting 10 cm back and 8 cm
# up (chair.suspension.fore_aft_rest, rest_raise), the card's recline.
CANDIDATE = dict(fore_aft=-0.10, drop=-0.08)
POSTURES = {p.name: p for p in (
    Posture("level seat", _recline(0.0)),
    Posture("card: recline 0.2", _recline(0.2)),
    Posture("recline 0.3", _recline(0.3)),
    Posture("recline 0.4", _recline(0.4)),
    Posture("recline 0.2, seat 5 cm fwd", _recline(0.2), fore_aft=0.05),
    Posture("recline 0.2, seat 10 cm down", _recline(0.2), drop=0.10),
    # Where the seat was at the touches of the shipped policy with it 10
    # cm back: swung 7 cm forwards and 11 cm down on its springs.
    Posture("recline 0.2, seat 3 cm back, 11 cm down", _recline(0.2),
            fore_aft=-0.03, drop=0.11),
    Posture("recline 0.2, seat 6 cm back", _recline(0.2), fore_aft=-0.06),
    Posture("recline 0.2, seat 10 cm back", _recline(0.2), fore_aft=-0.10),
    Posture("recline 0.2, seat 12 cm back", _recline(0.2), fore_aft=-0.12),
    Posture("candidate: recline 0.2, seat 10 cm back, 8 cm up",
            _recline(0.2), **CANDIDATE),
    # The candidate's springs swung as at those touches.
    Posture("candidate swung 7 cm fwd, 11 cm down", _recline(0.2),
            fore_aft=-0.03, drop=0.03),
    Posture("recline 0.2, footrest raised 0.5", _recline(0.2),
            footrest=-0.5),
    Posture("recline 0.2, footrest raised 1.57", _recline(0.2),
            footrest=-1.5708),
    Posture("recline 0.2, legs raised 0.5", _recline(0.2), footrest=-0.5,
            legs_follow=True),
    Posture("recline 0.2, legs raised 1.57", _recline(0.2),
            footrest=-1.5708, legs_follow=True),
    Posture("recline 0.2, legs tucked 0.52", _recline(0.2), footrest=0.5236,
            legs_follow=True),
    Posture("recline 0.2, stance 0.49", _recline(0.2)
            + (("stance_depth", 0.49),)),
    Posture("recline 0.2, stance 0.54", _recline(0.2)
            + (("stance_depth", 0.54),)),
)}
# The postures the figure draws, and those the other scenes are measured in.
KEY = ("level seat", "card: recline 0.2", "recline 0.4",
       "recline 0.2, seat 10 cm back",
       "candidate: recline 0.2, seat 10 cm back, 8 cm up",
       "candidate swung 7 cm fwd, 11 cm down",
       "recline 0.2, legs tucked 0.52", "recline 0.2, stance 0.54")


class Scene:
  """The card's env on one staircase: model, touch samples, stair boxes."""

  def __init__(self, name: str, posture: Posture):
    meta = json.loads((CARD / "meta.json").read_text())
    cfg = evaluate.env_config(meta, evaluate.Scenario(
        task="ascent", stairs=name,
        extra=tuple((k, str(v)) for k, v in posture.overrides)))
    env = env_lib.StairEnv(cfg)
    self.config = cfg
    self.model = env.mj_model
    if posture.legs_follow:
      _turn_legs(self.model, posture.footrest)
    self.data = mujoco.MjData(self.model)
    mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
    self.samples = env.judge.body_samples
    a = env.arena
    riser = env.arena.built.spec.riser
    self.centers = np.asarray(a.box_centers(a.fixed(riser)))
    self.boxes = a.solid
    self.built = env.arena.built
    self.riser = riser
    self.plant = env.chair_plant
    stance = control.stance_feet(cfg)
    self.front_x = float(stance[0, 0])  # m, trunk frame
    self.spacing = float(stance[0, 0] - stance[2, 0])  # m, front to rear
    self.depth = float(cfg.stance_depth)
    m = self.model
    self.chair_qpos = np.array(
        [m.joint(n).qposadr[0] for n in constants.CHAIR_JOINTS])
    self.slides = {n: m.joint(n).qposadr[0] for n in
                   (suspension.JOINT, suspension.HORIZONTAL[0])
                   if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0}
    self.part = np.array([_part(m, g) for g in self.samples.geom])
    self.start_y = self.built.start("ascent").y

  def toe_height(self, x):
    """Height (m) of a toe sphere's centre resting at plan x on the walking
    line: on a tread, or rolling over a nosing within a radius of it."""
    u = np.linspace(-TOE_RADIUS, TOE_RADIUS, 41)
    ground = self.built.surface_height(x + u, np.full_like(u, self.start_y),
                                       self.riser)
    return float(np.max(ground + np.sqrt(TOE_RADIUS ** 2 - u ** 2)))

  def trunk_pose(self, toe_x, lean):
    """(trunk position (3,), nose-up pitch rad) for the front toes at
    plan x `toe_x` and the trunk `lean` m ahead of its stance."""
    front = np.array([toe_x, self.toe_height(toe_x)])
    pitch = 0.0
    for _ in range(8):  # the rear toes' x depends on the pitch
      rear_x = toe_x - self.spacing * math.cos(pitch)
      rise = front[1] - self.toe_height(rear_x)
      pitch = math.asin(np.clip(rise / self.spacing, -1, 1))
    # The front toe in the trunk frame: (front_x - lean, 0, -depth).
    local = np.array([self.front_x - lean, -self.depth])
    c, s = math.cos(pitch), math.sin(pitch)
    rotated = np.array([c * local[0] - s * local[1],
                        s * local[0] + c * local[1]])
    pos = front - rotated
    return np.array([pos[0], self.start_y, pos[1]]), pitch

  def points(self, pos, pitch, jitter, posture: Posture):
    """(P, 3) touch sample centres (m, world) with the trunk at `pos` and
    nose-up `pitch` + `jitter` (rad) and the chair at its rule's target:
    the arm follows the low-passed pitch (`pitch`), the seat tilt the
    rest."""
    m, d = self.model, self.data
    d.qpos[:3] = pos
    now = pitch + jitter
    d.qpos[3:7] = [math.cos(-now / 2), 0, math.sin(-now / 2), 0]
    arm = float(np.clip(pitch, 0.0, self.config.chair.arm_max))
    fb = chair.Feedback.at_rest(arm, len(self.plant.horizontal_dirs[0]))
    d.qpos[self.chair_qpos] = np.asarray(chair.targets(
        self.config.chair, pitch, now, False, fb, self.plant))
    d.qpos[self.chair_qpos[constants.CHAIR_JOINTS.index("chair_footrest")]
           ] += posture.footrest
    if suspension.HORIZONTAL[0] in self.slides:
      d.qpos[self.slides[suspension.HORIZONTAL[0]]] = posture.fore_aft
    if suspension.JOINT in self.slides:
      d.qpos[self.slides[suspension.JOINT]] = -posture.drop
    mujoco.mj_kinematics(m, d)
    return np.asarray(touch.world_points(
        self.samples, d.geom_xpos, d.geom_xmat.reshape(-1, 3, 3)))

  def clearance(self, points):
    """(..., P) clearance (m) of (..., P, 3) sample centres to the stairs
    and the floor: signed distance less the sample's radius."""
    flat = points.reshape(-1, 3)
    dist = np.asarray(touch.box_distance(flat, self.centers, self.boxes))
    dist = np.minimum(dist.min(axis=1), flat[:, 2]).reshape(points.shape[:-1])
    return dist - self.samples.radius


def _turn_legs(m: mujoco.MjModel, angle: float):
  """Turns the passenger's shins and feet about the knees by `angle` rad
  about the seat's y axis, the footrest joint's sense (in place)."""
  turn = np.zeros(4)
  mujoco.mju_axisAngle2Quat(turn, np.array([0.0, 1.0, 0.0]), angle)
  rot = np.zeros(9)
  mujoco.mju_quat2Mat(rot, turn)
  rot = rot.reshape(3, 3)
  for side in ("left", "right"):
    for part in ("shank", "foot"):
      g = m.geom(f"passenger_{part}_{side}").id
      knee = KNEE + [0.0, m.geom_pos[g][1], 0.0]
      m.geom_pos[g] = knee + rot @ (m.geom_pos[g] - knee)
      quat = np.zeros(4)
      mujoco.mju_mulQuat(quat, turn, m.geom_quat[g])
      m.geom_quat[g] = quat


def _part(m: mujoco.MjModel, g: int) -> str:
  """Which of PARTS a touch-sampled geom belongs to."""
  body, name = m.body(m.geom_bodyid[g]).name, m.geom(g).name
  if body == "chair_footrest":
    return "footrest"
  if body == constants.PASSENGER_BODY:
    return {"foot": "feet", "shank": "shins"}.get(
        name.split("_")[1], "passenger")
  if body == constants.ROOT_BODY:
    return "trunk"
  return "seat"


def sweep(scene: Scene, posture: Posture):
  """(len(SWEEP), len(PARTS)) least clearance over leans and jitters,
  and (len(SWEEP), len(PARTS)) the nominal pose's (no lean, no jitter)."""
  poses = [(x, lean, jitter) for x in SWEEP for lean in LEANS
           for jitter in JITTER_DEG]
  pts = np.stack([scene.points(*scene.trunk_pose(x, lean), math.radians(j),
                               posture) for x, lean, j in poses])
  c = scene.clearance(pts).reshape(len(SWEEP), len(LEANS), len(JITTER_DEG), -1)
  per = np.stack([c[..., scene.part == p].min(axis=-1) for p in PARTS], -1)
  return (per.min(axis=(1, 2)),
          per[:, LEANS.index(0.0), JITTER_DEG.index(0.0)])


def row(scene_name, posture, worst, nominal) -> dict:
  least = worst.min(axis=1)
  i = int(np.argmin(least))
  return {
      "scene": scene_name,
      "posture": posture.name,
      "min_m": float(least[i]),
      "part": PARTS[int(np.argmin(worst[i]))],
      "toe_x_m": float(SWEEP[i]),
      "nominal_min_m": float(nominal.min()),
      **{f"{p}_m": float(worst[:, k].min()) for k, p in enumerate(PARTS)},
  }


def table(rows) -> str:
  head = ["scene", "posture", "least clearance m (part, front toes at x m)",
          "nominal pose m", *[f"{p} m" for p in PARTS]]
  out = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
  for r in rows:
    cells = [r["scene"], r["posture"],
             f"{r['min_m']:+.3f} ({r['part']}, {r['toe_x_m']:+.2f})",
             f"{r['nominal_min_m']:+.3f}",
             *[f"{r[f'{p}_m']:+.3f}" for p in PARTS]]
    out.append("| " + " | ".join(cells) + " |")
  return "\n".join(out)


def figure(curves, path: pathlib.Path, scene_name: str):
  """Least clearance along the climb, one line per posture."""
  import matplotlib  # pylint: disable=import-outside-toplevel
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt  # pylint: disable=import-outside-toplevel

  fig, ax = plt.subplots(figsize=(11, 4.5))
  for name, least in curves.items():
    ax.plot(SWEEP, least * 100, label=name)
  ax.axhline(0, color="k", lw=0.8)
  ax.axhline(MARGIN * 100, color="k", lw=0.8, ls=":")
  ax.set_xlabel("front toes' plan x from the first riser (m)")
  ax.set_ylabel("least clearance over leans and pitch jitter (cm)")
  ax.set_title(f"{scene_name}: chair, passenger and trunk to the stairs")
  ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
  ax.grid(alpha=0.3)
  fig.tight_layout()
  fig.savefig(path, dpi=120)


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  p.add_argument("--scenes", default="steep_20,steep_18,straight")
  p.add_argument("--postures", help="names separated by ; (default: all on"
                 " the first scene, the figure's on the others)")
  p.add_argument("--json", type=pathlib.Path)
  p.add_argument("--figure", type=pathlib.Path)
  args = p.parse_args(argv)
  rows, curves = [], {}
  scenes = args.scenes.split(",")
  for scene_name in scenes:
    names = (args.postures.split(";") if args.postures
             else POSTURES if scene_name == scenes[0] else KEY)
    for name in names:
      posture = POSTURES[name]
      scene = Scene(scene_name, posture)
      worst, nominal = sweep(scene, posture)
      rows.append(row(scene_name, posture, worst, nominal))
      if scene_name == scenes[0] and name in KEY:
        curves[name] = worst.min(axis=1)
  print(table(rows))
  if args.json:
    args.json.write_text(json.dumps(rows, indent=1))
  if args.figure:
    figure(curves, args.figure, scenes[0])
  return 0


if __name__ == "__main__":
  sys.exit(main())
