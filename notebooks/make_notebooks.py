"""Writes the three notebooks (run: python notebooks/make_notebooks.py).

They read a training workdir from $QUADCHAIR_RUN (default runs/ascent) and a
policy from $QUADCHAIR_POLICY (default: that workdir).
"""

import pathlib

import nbformat

HERE = pathlib.Path(__file__).parent

SETUP = """import json, os, pathlib
import matplotlib.pyplot as plt
import numpy as np

RUN = pathlib.Path(os.environ.get("QUADCHAIR_RUN", "../runs/ascent"))
rows = [json.loads(l) for l in open(RUN / "metrics.jsonl")]
steps = np.array([r["env_steps"] for r in rows])
def series(key):
    return np.array([np.nan if r.get(key) is None else r[key] for r in rows], float)
print(f"{RUN}: {len(rows)} iterations, {steps[-1]:,} env steps")"""

REWARDS = [
    ("markdown", "# Reward terms over training\n\nEach term of the reward "
     "(the paper's five and the named shaping terms), as the mean scaled "
     "value per control step, and the episode return: the counterparts of "
     "the paper's figures 25 (ascent) and 27 (descent). Set `QUADCHAIR_RUN` "
     "to a training workdir."),
    ("code", SETUP),
    ("code", """terms = sorted(k for k in rows[-1] if k.startswith("reward/"))
fig, axes = plt.subplots(len(terms) // 3 + 1, 3, figsize=(12, 3 * (len(terms) // 3 + 1)))
for ax, key in zip(axes.flat, terms + ["episode/return"]):
    ax.plot(steps / 1e6, series(key))
    ax.set_title(key); ax.set_xlabel("env steps (M)")
for ax in list(axes.flat)[len(terms) + 1:]:
    ax.axis("off")
fig.tight_layout()
plt.show()"""),
    ("code", """fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(steps / 1e6, series("episode/success"), label="success")
ax.plot(steps / 1e6, series("episode/fall"), label="fall")
ax.set_xlabel("env steps (M)"); ax.set_ylabel("fraction of episodes"); ax.legend()
plt.show()"""),
]

CURRICULUM = [
    ("markdown", "# Curriculum over training\n\nThe mean curriculum level of "
     "the environments and its three parameters -- kick (riser) height, goal "
     "distance and passenger mass -- over env steps: the paper's figure 24 "
     "(distance and mass rise first, then the kick)."),
    ("code", SETUP),
    ("code", """fig, axes = plt.subplots(1, 4, figsize=(14, 3))
for ax, (key, scale, label) in zip(axes, [
        ("curriculum/level", 1, "level"),
        ("curriculum/riser", 100, "kick height (cm)"),
        ("curriculum/distance", 1, "goal distance (m)"),
        ("curriculum/mass", 1, "passenger (kg)")]):
    ax.plot(steps / 1e6, series(key) * scale)
    ax.set_title(label); ax.set_xlabel("env steps (M)")
fig.tight_layout()
plt.show()"""),
    ("markdown", "## The population at each level\n\nThe mean level is no "
     "measure of progress: once envs revisit lower levels it settles below "
     "the top even at perfect success. Left: the share of envs at the top "
     "level and the top level's training success rate (the population's "
     "table, `curriculum.Table`; one stop rule reads it), the exams' success "
     "(dots: the mean-action policy at full difficulty, judged as the "
     "evaluator judges, `quadchair/exam.py`; the other stop rule reads "
     "them), with the frontier (the lowest level not yet passed). Middle: the share of envs on each "
     "level. Right: each level's success rate over its recent episodes "
     "(blank until a level has one)."),
    ("code", """levels = sorted(int(k.rsplit("_L", 1)[1]) for k in rows[-1]
                if k.startswith("curriculum/share_L"))
fig, axes = plt.subplots(1, 3, figsize=(15, 3.5))
ax = axes[0]
ax.plot(steps / 1e6, series("curriculum/top_share"), label="share at the top")
ax.plot(steps / 1e6, series("curriculum/top_success"), label="top-level success")
ax.plot(steps / 1e6, series("exam/success"), "o", label="exam success")
ax.set_ylim(0, 1.05); ax.set_xlabel("env steps (M)"); ax.legend(loc="upper left")
twin = ax.twinx()
twin.plot(steps / 1e6, series("curriculum/frontier"), "k:", label="frontier")
twin.set_ylabel("frontier level"); twin.set_ylim(-0.5, max(levels) + 0.5)
shares = np.array([series(f"curriculum/share_L{i}") for i in levels])
axes[1].stackplot(steps / 1e6, np.nan_to_num(shares),
                  labels=[f"L{i}" for i in levels])
axes[1].set_xlabel("env steps (M)"); axes[1].set_ylabel("share of envs")
axes[1].legend(fontsize=7, ncol=2, loc="upper left")
for i in levels:
    axes[2].plot(steps / 1e6, series(f"curriculum/success_L{i}"), label=f"L{i}")
axes[2].set_ylim(0, 1.05); axes[2].set_xlabel("env steps (M)")
axes[2].set_ylabel("success rate"); axes[2].legend(fontsize=7, ncol=2)
fig.tight_layout()
plt.show()"""),
    ("markdown", "## Per staircase\n\nA run over a mix of staircases whose "
     "table is kept per staircase (`env.curriculum.by_stairs`): each "
     "staircase's frontier (left) and its top level's training success "
     "(right). The run's own frontier and top success above are the lowest "
     "staircase's."),
    ("code", """names = sorted(k.split("/")[1] for k in rows[-1]
               if k.startswith("curriculum/") and k.endswith("/frontier")
               and k.count("/") == 2)
if not names:
    print("one table for all staircases (no env.curriculum.by_stairs)")
else:
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
    for name in names:
        axes[0].plot(steps / 1e6, series(f"curriculum/{name}/frontier"),
                     label=name)
        axes[1].plot(steps / 1e6, series(f"curriculum/{name}/top_success"),
                     label=name)
    axes[0].set_ylabel("frontier level"); axes[1].set_ylim(0, 1.05)
    axes[1].set_ylabel("top-level success")
    for ax in axes:
        ax.set_xlabel("env steps (M)"); ax.legend(fontsize=7)
    fig.tight_layout()
    plt.show()"""),
]

ROLLOUT = [
    ("markdown", "# A rollout in CPU MuJoCo\n\nOne evaluation episode of a "
     "trained policy (`QUADCHAIR_POLICY`: a workdir, a checkpoint or an "
     "exported policy) at full difficulty, its video and the passenger's "
     "comfort: seat pitch and roll, vertical acceleration and its spectrum, "
     "and the seat's acceleration spectra before and after the ISO 2631-1 "
     "frequency weightings (Wd for x and y, Wk for z)."),
    ("code", """import os, pathlib
os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib.pyplot as plt
import mediapy
import numpy as np
from quadchair import evaluate, render

POLICY = os.environ.get("QUADCHAIR_POLICY", os.environ.get("QUADCHAIR_RUN", "../runs/ascent"))
from quadchair import checkpoint
meta = checkpoint.load_policy(POLICY)[2]
worker = evaluate.Worker(POLICY, evaluate.Scenario(meta["task"]))
renderer = render.Renderer(worker.sim.model, 320, 240, camera="track")
frames, traces = [], {}
row = worker.episode(0, frames=frames, renderer=renderer, traces=traces)
renderer.close()
print({k: row[k] for k in ("success", "fall", "time_s", "seat_pitch_peak_deg", "passenger_acc_z_rms", "passenger_acc_z_hz")})"""),
    ("code", """render.use_bundled_ffmpeg()
mediapy.show_video(frames, fps=25, width=320)"""),
    ("code", """t = traces["time_s"]
fig, axes = plt.subplots(1, 3, figsize=(14, 3))
axes[0].plot(t, traces["seat_pitch_deg"], label="pitch")
axes[0].plot(t, traces["seat_roll_deg"], label="roll")
axes[0].set_xlabel("s"); axes[0].set_ylabel("seat (deg)"); axes[0].legend()
axes[1].plot(t, traces["passenger_acc_z"])
axes[1].set_xlabel("s"); axes[1].set_ylabel("passenger vertical acc (m/s^2)")
acc = traces["passenger_acc_z"] - traces["passenger_acc_z"].mean()
freq = np.fft.rfftfreq(len(acc), t[1] - t[0]) if len(acc) > 1 else np.zeros(1)
axes[2].plot(freq, np.abs(np.fft.rfft(acc)))
axes[2].set_xlabel("Hz"); axes[2].set_ylabel("|FFT|")
fig.tight_layout()
plt.show()"""),
    ("code", """from scipy import signal
from quadchair import comfort
print({k: row[k] for k in ("seat_aw_x", "seat_aw_y", "seat_aw_z", "seat_av", "seat_band", "seat_comfort_error")})
fs = 1.0 / worker.sim.model.opt.timestep
fig, axes = plt.subplots(1, 3, figsize=(14, 3))
for i, (ax, name) in enumerate(zip(axes, ("x (Wd)", "y (Wd)", "z (Wk)"))):
    for sig, label in ((traces["seat_acc"][:, i], "unweighted"), (traces["seat_aw"][:, i], "weighted")):
        if np.all(np.isfinite(sig)):  # NaN: too short to weight
            f, p = signal.welch(sig, fs, nperseg=min(len(sig), 512))
            ax.loglog(f[1:], np.sqrt(p[1:]) + 1e-12, label=label)
    ax.axvspan(*comfort.BAND_HZ, alpha=0.1)
    ax.set_title(f"seat {name}"); ax.set_xlabel("Hz"); ax.set_ylabel("m/s^2 / sqrt(Hz)")
axes[0].legend()
fig.tight_layout()
plt.show()"""),
]


def write(name, cells):
  nb = nbformat.v4.new_notebook()
  nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                               "language": "python"}
  for kind, src in cells:
    make = nbformat.v4.new_markdown_cell if kind == "markdown" else (
        nbformat.v4.new_code_cell)
    nb.cells.append(make(src))
  nbformat.write(nb, HERE / name)


if __name__ == "__main__":
  write("rewards.ipynb", REWARDS)
  write("curriculum.ipynb", CURRICULUM)
  write("rollout.ipynb", ROLLOUT)
  print("wrote rewards.ipynb, curriculum.ipynb, rollout.ipynb")
