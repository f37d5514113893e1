"""Lock-step against the original code (tools/differential, docs/differential.md): the original's
learning in Octave and the reference path on the same draws. Needs a clone of dleottau/Thesis-DRL
(``DRIBBLE_ORIGINAL=/path/to/clone``) and ``octave`` on PATH; ``pytest -m differential``."""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

import numpy as np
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


def test_cosh_rules_in_lock_step_once_the_geometry_is_resynchronised(tmp_path):
    """CoSh's first episode drifts past a reward threshold at step 137 through the two geometries'
    rounding (docs/differential.md); started every step from the original's world, the same draws
    give the same actions, cells and rewards to one step's rounding, and Q tables to 1e-6."""
    h = harness()
    method = h.METHODS["cosh_pessimistic"]
    mat = h.run_original(Path(CLONE), method, 2, [1, 2], 1, tmp_path)
    orig = h.load_original(mat)
    free = h.compare(orig, *h.run_dribble(method, orig, 2, h.EXACT)[:3])
    assert free["first_divergence"] is not None  # the harness sees the drift it documents
    mine, stats, tables, error, _, arng = h.run_dribble(method, orig, 2, h.EXACT, resync=True)
    res = h.compare(orig, mine, stats, tables)
    assert error is None and not arng.errors
    assert res["first_divergence"] is None
    assert res["steps_compared"] == res["steps_original"] > free["steps_compared"]
    assert res["episode_steps_equal"] and res["episode_faults_equal"]
    assert res["max_state_diff"] < 1e-5
    assert max(res["max_dQ"].values()) < 1e-6


def test_the_test_protocol_on_the_stored_tables_in_lock_step(tmp_path):
    """NASh's Table 2 test as committed (58ce140: TRANSFER -1, its stored tables, NOISE 0.15) and
    dribble's test protocol on the same tables imported: the same steps, resynchronised, and neither
    changes a table."""
    h = harness()
    method = h.METHODS["nash_optimistic_test"]
    mat = h.run_original(Path(CLONE), method, 2, [1, 2], 1, tmp_path, schedule=h.TEST_EPISODES)
    orig = h.load_original(mat)
    stored = h.stored_tables(Path(CLONE), method)
    mine, stats, tables, error, _, arng = h.run_dribble(method, orig, 2, h.EXACT, h.TEST_EPISODES, resync=True,
                                                        tables=stored)
    res = h.compare(orig, mine, stats, tables)
    assert error is None and not arng.errors
    assert res["first_divergence"] is None
    assert res["steps_compared"] == res["steps_original"] > 0
    assert res["episode_steps_equal"] and res["episode_faults_equal"]
    assert max(res["max_dQ"].values()) == 0.0
    assert all((tables[e] == np.stack(stored)).all() for e in tables)  # frozen: the stored tables as they were
