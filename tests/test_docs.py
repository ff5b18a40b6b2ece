"""The docs' relative links lead somewhere (issue 31: paths that the
README, experiments/ and the model cards name keep working)."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")  # [text](target)


def _docs() -> list[pathlib.Path]:
  return ([ROOT / "README.md"] + sorted((ROOT / "experiments").rglob("*.md"))
          + sorted((ROOT / "models").rglob("README.md")))


def test_every_relative_link_in_the_docs_resolves():
  links, broken = 0, []
  for doc in _docs():
    for target in LINK.findall(doc.read_text()):
      if re.match(r"[a-z]+:", target) or target.startswith("#"):
        continue  # a URL or an anchor on the same page
      links += 1
      if not (doc.parent / target.split("#")[0]).exists():
        broken.append(f"{doc.relative_to(ROOT)}: {target}")
  assert links > 20  # the README and experiments/README.md link a lot
  assert not broken, broken
