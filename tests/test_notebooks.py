"""The three notebooks run top to bottom on a real (tiny) training run.

Each is executed in a fresh kernel with nbclient, pointed at the session's
tiny training workdir; a cell that raises fails the test with its traceback.
"""

import pathlib

import nbclient
import nbformat
import pytest

NOTEBOOKS = pathlib.Path(__file__).resolve().parent.parent / "notebooks"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rewards", "curriculum", "rollout"])
def test_notebook_runs(name, straight, monkeypatch):
  monkeypatch.setenv("QUADCHAIR_RUN", str(straight))
  monkeypatch.setenv("QUADCHAIR_POLICY", str(straight))
  nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
  client = nbclient.NotebookClient(
      nb, timeout=600, kernel_name="python3",
      resources={"metadata": {"path": str(NOTEBOOKS)}})
  client.execute()
  outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
  assert not [o for o in outputs if o.output_type == "error"]
  # Every notebook draws at least one figure or shows a video.
  assert any("image/png" in o.get("data", {}) or "text/html" in o.get(
      "data", {}) for o in outputs), name


def test_notebooks_match_their_generator():
  """The .ipynb files are what make_notebooks.py writes (no stale copies)."""
  import importlib.util  # pylint: disable=import-outside-toplevel

  spec = importlib.util.spec_from_file_location(
      "make_notebooks", NOTEBOOKS / "make_notebooks.py")
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  for name, cells in [("rewards", module.REWARDS),
                      ("curriculum", module.CURRICULUM),
                      ("rollout", module.ROLLOUT)]:
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    assert [c.source for c in nb.cells] == [src for _, src in cells], name
