"""The training exam against the evaluator, on a run's checkpoints.

Issue 28, item 5: a run should end when its task is learnt as the
evaluator judges it. This plays the exam that `train.stop_exam_success`
reads (quadchair/exam.py: the evaluator's env config on the training
backend, the mean action, each env's first episode) on saved checkpoints,
so its success can be set beside `quadchair.evaluate`'s on the same ones:

  python experiments/scale/exam_check.py /work/runs/descent_4096_stagger \
      --steps 14000000 16000000 --episodes 128 --out exam_check.json

A step names the first checkpoint at or after it. C MuJoCo backend (the
CPU's); prints one JSON line per checkpoint.
"""

import argparse
import json
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))


def _checkpoint(run: pathlib.Path, step: int) -> pathlib.Path:
  saved = sorted(int(p.name) for p in (run / "checkpoints").iterdir()
                 if p.name.isdigit())
  later = [s for s in saved if s >= step]
  if not later:
    sys.exit(f"exam_check: no checkpoint at or after {step:,} in {run}"
             f" (the last is {saved[-1] if saved else 'none'})")
  return run / "checkpoints" / str(later[0])


def main() -> None:
  ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  ap.add_argument("run", type=pathlib.Path)
  ap.add_argument("--steps", type=int, nargs="+", required=True)
  ap.add_argument("--episodes", type=int, default=128)
  ap.add_argument("--seed", type=int, default=0)
  ap.add_argument("--out", type=pathlib.Path)
  args = ap.parse_args()

  import ml_collections  # pylint: disable=import-outside-toplevel

  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel
  from quadchair import exam  # pylint: disable=import-outside-toplevel
  from quadchair import ppo  # pylint: disable=import-outside-toplevel

  rows, ex = [], None
  for step in args.steps:
    path = _checkpoint(args.run, step)
    networks, params, meta = checkpoint.load_policy(path)
    if ex is None:
      cfg = ml_collections.ConfigDict(meta["config"])
      cfg.env.backend = "mujoco"
      ex = exam.Exam(cfg, ppo.make_inference_fn(networks), args.episodes)
    t = time.monotonic()
    row = {"checkpoint": str(path), "env_steps": int(path.name),
           **ex(params, seed=args.seed),
           "wall_s": round(time.monotonic() - t, 1)}
    print(json.dumps(row), flush=True)
    rows.append(row)
  if args.out:
    args.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
  main()
