"""The staircase set's grid as one markdown table (issue 30).

  python -m quadchair.evaluate --grid experiments/stairs/grid.json \
      --grid-dir /work/runs/stairs_grid
  python experiments/stairs/report.py /work/runs/stairs_grid \
      --out experiments/stairs/results.md

One row per staircase of `quadchair.stairs.EVALUATION_SET`, one column
group per task, from the grid's cell reports (GRID_DIR/cells/*.json):
success with its 95 % interval, falls, reached and the seat's a_w z, beside
the staircase's riser, tread along the walking line and pitch. Nothing is
typed by hand: rerun the grid and this script to refresh it.
"""

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from quadchair import evaluate  # pylint: disable=wrong-import-position
from quadchair import stairs  # pylint: disable=wrong-import-position

TASKS = ("ascent", "descent")


def load_cells(grid_dir: pathlib.Path) -> dict:
  """{(task, staircase name): report} of the grid's finished cells."""
  cells = {}
  for path in sorted((grid_dir / "cells").glob("*.json")):
    report = json.loads(path.read_text())
    cell = report["cell_key"]["cell"]
    cells[(cell["task"], cell.get("stairs", "straight"))] = report
  return cells


def _relative(path: str) -> str:
  p = pathlib.Path(path)
  return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else path


def _cell(report: dict | None) -> str:
  if report is None:
    return "not run | - | -"
  lo, hi = report["success_ci95"]
  aw = (report.get("seat_aw_z") or {}).get("mean")
  return (f"{report['success_rate']:.3f} ({lo:.2f}-{hi:.2f}) |"
          f" {report['falls']} of {report['episodes']} |"
          f" {'-' if aw is None else f'{aw:.2f}'}")


def table(cells: dict) -> str:
  rows = [
      "| staircase | geometry and pitch | ascent: success (95 % CI) |"
      " falls | seat a_w z m/s^2 | descent: success (95 % CI) | falls |"
      " seat a_w z m/s^2 |",
      "| --- | --- | --- | --- | --- | --- | --- | --- |",
  ]
  for name in stairs.EVALUATION_SET:
    any_report = cells.get(("ascent", name)) or cells.get(("descent", name))
    if any_report is None:
      continue
    where = evaluate.describe_staircase(any_report["staircase"])
    rows.append(f"| {name} | {where} | "
                + " | ".join(_cell(cells.get((t, name))) for t in TASKS)
                + " |")
  return "\n".join(rows)


def main():
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("grid_dir", type=pathlib.Path)
  p.add_argument("--out", type=pathlib.Path)
  args = p.parse_args()
  cells = load_cells(args.grid_dir)
  if not cells:
    sys.exit(f"error: no finished cells in {args.grid_dir / 'cells'}: run"
             " the grid first")
  some = next(iter(cells.values()))
  policies = {t: r["cell_key"] for (t, _), r in cells.items()}
  text = "\n".join([
      "# The staircase set, both ways",
      "",
      "Written by",
      "",
      "    " + " ".join(["python experiments/stairs/report.py"]
                      + sys.argv[1:]),
      "",
      f"from the grid's cell reports ({some['episodes']} episodes a cell,"
      " seeds from 0; each policy with its model card's env settings):"
      + "".join(f" {t}: `{_relative(k['checkpoint'])}`"
                f" ({k['env_steps']:,} env steps)"
                f"{';' if t != list(policies)[-1] else '.'}"
                for t, k in policies.items()),
      "",
      table(cells),
      "",
  ])
  if args.out:
    args.out.write_text(text)
  print(text)


if __name__ == "__main__":
  main()
