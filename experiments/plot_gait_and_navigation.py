"""Plots the TG blends (seed paper figs. 16-19) and the navigation fields.

Usage: python experiments/plot_gait_and_navigation.py --out experiments/figures

Writes gait_blends.png and nav_<scene>.png (straight, L-shaped and spiral
staircases; ascent and descent goals).
"""

import argparse
import math
import pathlib

import jax
import jax.numpy as jp
import matplotlib.pyplot as plt
import numpy as np

from quadchair import constants
from quadchair import gait
from quadchair import navigation
from quadchair import posture
from quadchair import stairs

# (title, twist (forward, left)); paper twists are (forward, right).
BLENDS = (
    ("fig. 16 straight\ntwist (1, 0)", (1.0, 0.0)),
    ("fig. 17 backward\ntwist (-1, 0)", (-1.0, 0.0)),
    ("fig. 18 right, half speed\npaper (0, 0.5) = ours (0, -0.5)", (0.0, -0.5)),
    ("left, half speed\ntwist (0, 0.5)", (0.0, 0.5)),
    (
        "fig. 19 diagonal right\npaper (0.5, 0.5) = ours (0.5, -0.5)",
        (0.5, -0.5),
    ),
    ("diagonal left\ntwist (0.5, 0.5)", (0.5, 0.5)),
)
SCENES = (
    ("stairs", "straight"),
    ("l_shaped", "L-shaped"),
    ("spiral", "spiral"),
)
LEG_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def _implied_body_motion(twist, params):
  """Body (vx, vy, wz) a rigid stance would give (per unit phase rate)."""
  phase = jp.full((4,), math.pi / 2)  # mid stance for every leg
  dxy = jax.jacfwd(
      lambda p: gait.blend(p, jp.asarray(twist), 1.0, params)[..., :2]
  )(phase)
  v = -np.asarray(jp.einsum("lkl->lk", dxy))  # ground speed of the body
  p = posture.NOMINAL_FEET[:, :2]
  wz = np.sum(p[:, 0] * v[:, 1] - p[:, 1] * v[:, 0]) / np.sum(p**2)
  return v.mean(0), wz


def plot_gait(out: pathlib.Path):
  params = gait.GaitParams()
  phase = np.linspace(0.0, 2 * math.pi, 361)
  fig, axes = plt.subplots(2, len(BLENDS), figsize=(4 * len(BLENDS), 8.5))
  for col, (title, twist) in enumerate(BLENDS):
    off = np.asarray(
        gait.blend(
            jp.asarray(np.tile(phase[:, None], (1, 4))),
            jp.asarray(twist),
            1.0,
            params,
        )
    )  # (P, 4, 3)
    ax = axes[0, col]
    ax.add_patch(plt.Rectangle((-0.35, -0.2), 0.7, 0.4, fc="0.9", ec="0.5"))
    stance = phase < math.pi
    for leg in range(4):
      base = posture.NOMINAL_FEET[leg]
      path = base[:2] + off[:, leg, :2]
      ax.plot(
          path[stance, 0],
          path[stance, 1],
          "-",
          lw=3,
          color=LEG_COLORS[leg],
          label=constants.LEGS[leg],
      )
      a, b = path[0], path[180]  # stance: the foot moves a -> b
      if np.linalg.norm(b - a) > 1e-6:
        ax.annotate(
            "",
            b + (0, 0.06 * np.sign(base[1])),
            a + (0, 0.06 * np.sign(base[1])),
            arrowprops=dict(arrowstyle="->", color=LEG_COLORS[leg]),
        )
      ax.plot(*base[:2], "k+")
    v, wz = _implied_body_motion(twist, params)
    ax.annotate(
        "", v * 2.0, (0, 0), arrowprops=dict(arrowstyle="-|>", color="k", lw=2)
    )
    turn = "CCW (left)" if wz > 1e-6 else "CW (right)" if wz < -1e-6 else "none"
    ax.set_title(f"{title}\nbody turn: {turn}", fontsize=9)
    ax.set_xlim(-0.7, 0.7)
    ax.set_ylim(-0.6, 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("body x forward (m)")
    if col == 0:
      ax.set_ylabel("body y left (m)")
      ax.legend(fontsize=7, loc="lower center", ncol=4)
    ax = axes[1, col]
    ax.axvspan(math.pi, 2 * math.pi, color="0.93")
    for k, (name, style) in enumerate(
        (("x", "-"), ("y", "--"), ("z lift", ":"))
    ):
      ax.plot(phase, off[:, 0, k], style, color="tab:blue", label=f"FL {name}")
      ax.plot(
          phase, off[:, 1, k], style, color="tab:orange", label=f"FR {name}"
      )
    ax.set_xlabel("TG phase (rad); shaded: swing")
    ax.set_ylim(-0.2, 0.25)
    if col == 0:
      ax.set_ylabel("offset from base foot (m)")
      ax.legend(fontsize=7, ncol=2)
  fig.suptitle(
      "TG outputs after blending (stance = thick, arrows = stance"
      " foot motion relative to the body; black arrow = body motion)"
  )
  fig.tight_layout()
  fig.savefig(out / "gait_blends.png", dpi=90)
  plt.close(fig)


def _follow(arrays, goal_index, start, steps=800, step=0.05):
  """Kinematic path along the field from `start` (m)."""

  def body(xy, _):
    nxt = xy + step * navigation.lookup(
        arrays.direction, arrays.origin, arrays.resolution, goal_index, xy
    )
    return nxt, nxt

  _, path = jax.lax.scan(body, jp.asarray(start, jp.float32), None, steps)
  return np.asarray(path)


def plot_navigation(out: pathlib.Path):
  for name, label in SCENES:
    scene = stairs.build(stairs.scene_spec(name))
    heightmap = navigation.rasterize(scene)
    tasks = ("ascent", "descent")
    field = navigation.build_field(heightmap, [scene.goals[t] for t in tasks])
    arrays = navigation.FieldArrays.from_field(field)
    x, y = heightmap.cell_centers()
    res = heightmap.resolution
    extent = (
        x[0, 0] - res / 2,
        x[0, -1] + res / 2,
        y[0, 0] - res / 2,
        y[-1, 0] + res / 2,
    )
    span = (extent[1] - extent[0], extent[3] - extent[2])
    width = 6.5 if span[0] < 1.5 * span[1] else 9.0
    fig, axes = plt.subplots(
        1, 2, figsize=(2 * width, width * span[1] / span[0] + 1.2)
    )
    for g, (ax, task) in enumerate(zip(axes, tasks)):
      dist = np.where(field.walkable, field.distance[g], np.nan)
      im = ax.imshow(dist, origin="lower", extent=extent, cmap="viridis")
      grey = np.zeros(dist.shape + (4,))
      grey[~field.free] = (0.75, 0.75, 0.75, 1.0)
      grey[heightmap.blocked] = (0.2, 0.2, 0.2, 1.0)
      grey[field.free & ~field.walkable] = (0.9, 0.85, 0.85, 1.0)
      ax.imshow(grey, origin="lower", extent=extent)
      levels = np.unique(heightmap.heights)
      ax.contour(
          x,
          y,
          heightmap.heights,
          levels=(levels[1:] + levels[:-1]) / 2,
          colors="w",
          linewidths=0.4,
          alpha=0.6,
      )  # riser edges
      k = 4
      sel = field.walkable[::k, ::k]
      d = field.direction[g, ::k, ::k]
      ax.quiver(
          x[::k, ::k][sel],
          y[::k, ::k][sel],
          d[..., 0][sel],
          d[..., 1][sel],
          color="w",
          scale=40,
          width=0.003,
      )
      goal = scene.goals[task]
      ax.add_patch(
          plt.Rectangle(
              (
                  goal.center[0] - goal.half_size[0],
                  goal.center[1] - goal.half_size[1],
              ),
              2 * goal.half_size[0],
              2 * goal.half_size[1],
              fill=False,
              ec="r",
              lw=2,
          )
      )
      start = scene.starts[task]
      path = _follow(arrays, g, (start.x, start.y))
      ax.plot(path[:, 0], path[:, 1], "r-", lw=1.5)
      ax.annotate(
          "",
          (
              start.x + 0.4 * math.cos(start.yaw),
              start.y + 0.4 * math.sin(start.yaw),
          ),
          (start.x, start.y),
          arrowprops=dict(arrowstyle="-|>", color="m", lw=2),
      )
      ax.set_title(
          f"{label} {task}: geodesic distance (m), direction;"
          " red: goal, path; magenta: start heading",
          fontsize=9,
      )
      ax.set_xlabel("world x (m)")
      ax.set_ylabel("world y (m)")
      fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    fig.savefig(out / f"nav_{name}.png", dpi=90)
    plt.close(fig)


def main():
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument(
      "--out", type=pathlib.Path, default=pathlib.Path("experiments/figures")
  )
  args = parser.parse_args()
  args.out.mkdir(parents=True, exist_ok=True)
  plot_gait(args.out)
  plot_navigation(args.out)


if __name__ == "__main__":
  main()
