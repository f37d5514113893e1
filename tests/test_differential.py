"""Lock-step against the original code (tools/differential, docs/differential.md): the original's
learning in Octave and the reference path on the same draws. Needs a clone of dleottau/Thesis-DRL
(``DRIBBLE_ORIGINAL=/path/to/clone``) and ``octave`` on PATH; ``pytest -m differential``."""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.differential

ROOT = Path(__file__).resolve().parents[1]
CLONE = os.environ.get("DRIBBLE_ORIGINAL")
if not CLONE or shutil.which("octave") is None or shutil.which("mkoctfile") is None:
    pytest.skip("differential: set DRIBBLE_ORIGINAL to a clone of dleottau/Thesis-DRL and install octave",
                allow_module_level=True)


def harness():
    spec = importlib.util.spec_from_file_location("differential_harness", ROOT / "tools/differential/harness.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_dl_zeros_learns_in_lock_step(tmp_path):
    h = harness()
    method = h.METHODS["dl_zeros"]
    mat = h.run_original(Path(CLONE), method, 10, [1, 10], 1, tmp_path)
    orig = h.load_original(mat)
    mine, stats, tables, error, _, arng = h.run_dribble(method, orig, 10, h.EXACT)
    res = h.compare(orig, mine, stats, tables)
    assert error is None and not arng.errors
    assert res["first_divergence"] is None
    assert res["steps_compared"] == res["steps_original"] > 0
    assert res["episode_steps_equal"] and res["episode_faults_equal"]
    assert max(res["max_dQ"].values()) < 1e-8
