"""The guide's examples are the tested code (run from the source tree: the wheel ships no docs)."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tests" / "external_plugin"


def test_the_guide_shows_this_compiled_transfer():
    guide = (ROOT / "docs" / "plugins.md").read_text()
    code = (PACKAGE / "dribble_uniform_random" / "mix.py").read_text()
    assert code.split("from __future__ import annotations\n\n", 1)[1] in guide  # the module, but its docstring
