"""dribble-import: original .mat tables (built here with scipy.io.savemat in the original's layout) to
policy files, their state and action mapping, and jobs testing them with ``evaluate.policy``."""
from __future__ import annotations

import hashlib
import sys

import numpy as np
import pytest
import scipy.io

from dribble import importer
from dribble.config import ConfigError
from dribble.job import Job
from dribble.results import load_policy, load_table
from dribble.runner import build
from dribble_plugins.learners import features as feat

RHO, GAMMA, PHI = np.arange(0, 601, 50), np.arange(-30, 31, 10), np.arange(-30, 31, 10)
SPEEDS = {"vx": np.linspace(0, 100, 17), "vy": np.linspace(-40, 40, 17), "vtheta": np.linspace(-40, 40, 17)}
QUICK = ("evaluate.enabled=true", "evaluate.episodes=3", "evaluate.window=[1,3]", "store=null", "figures=false")


def tables(seed=0, n=3):
    """Background Q values in [-1, 0): a hand-placed 10 is every agent's greedy action where it is."""
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.0, 0.0, (637, 17)) for _ in range(n)]


def original_row(i_rho, i_gamma, i_phi):
    """The original's row (0-based) of a state: s = i_rho * 49 + i_gamma * 7 + i_phi."""
    return i_rho * 49 + i_gamma * 7 + i_phi


def save_results(path, qx, qy, qrot, **extra):
    """A result file as the original writes it: a struct ``results`` with Qok_x, Qok_y, Qok_rot."""
    scipy.io.savemat(path, {"results": {"Qok_x": qx, "Qok_y": qy, "Qok_rot": qrot,
                                        "time": np.zeros((5, 5)), **extra}})
    return path


def test_a_value_placed_in_the_mat_is_the_greedy_action_at_that_observation(tmp_path, compose_config):
    # (state indices, MATLAB action 1..17) per agent; observations a little off the cell centres
    placed = {"vx": ((5, 2, 6), 13), "vy": ((0, 6, 0), 1), "vtheta": ((12, 3, 1), 17)}
    qs = tables()
    obs = {}
    for i, (agent, ((r, g, p), a)) in enumerate(placed.items()):
        for q in qs:  # the same state holds every agent's placed value: one observation tests all three
            q[original_row(r, g, p), :] = -1.0
        obs[agent] = np.array([RHO[r] + 12.0, GAMMA[g] - 3.0, PHI[p] + 4.0])
    for i, (agent, ((r, g, p), a)) in enumerate(placed.items()):
        qs[i][original_row(r, g, p), a - 1] = 10.0
    mat = save_results(tmp_path / "results.mat", *qs)
    assert importer.main([str(mat), "-o", str(tmp_path / "p.npz")]) == 0
    arrays, meta = load_policy(tmp_path / "p.npz")

    plugins = build(compose_config())
    learner = plugins.learner
    learner.begin_run(np.random.default_rng(0))
    learner.load_policy(arrays)
    idx, val = np.zeros(1, dtype=np.int64), np.zeros(1)
    for i, (agent, ((r, g, p), a)) in enumerate(placed.items()):
        feat.features(learner.fspec, obs[agent], idx, val)
        assert idx[0] == original_row(r, g, p)  # our features number the states as the original does
        assert int(np.argmax(arrays["W"][i, idx[0]])) == a - 1
        speeds = learner.begin_episode(obs[agent], 0.0, 0.0, False)
        assert speeds[i] == SPEEDS[agent][a - 1]
    # every other value is where the original had it
    for i, q in enumerate(qs):
        np.testing.assert_array_equal(arrays["W"][i], q)


@pytest.mark.parametrize("lookup", ["rho", "full"])
def test_a_bare_rl_flc_table_drives_vx(tmp_path, compose_config, lookup):
    (q,) = tables(n=1)
    for r in range(13):
        q[original_row(r, 3, 3), r % 17] = 10.0  # the row RL-FLC learned: gamma = phi = 0
        q[original_row(r, 5, 0), (r + 1) % 17] = 10.0  # the row of gamma 20, phi -30 (the observation below)
    scipy.io.savemat(tmp_path / "Qx_1D.mat", {"Qx_1D": q})
    assert importer.main([str(tmp_path / "Qx_1D.mat"), "-o", str(tmp_path / "p.npz"), "--learner", "rl_flc"]) == 0
    arrays, meta = load_policy(tmp_path / "p.npz")
    assert meta["imported"]["variables"] == {"vx": "Qx_1D"} and meta["config"]["learner"]["name"] == "rl_flc"
    np.testing.assert_array_equal(arrays["W"][1:], 0.0)
    learner = build(compose_config("method=rl_flc", f"learner.test_lookup={lookup}")).learner
    learner.begin_run(np.random.default_rng(0))
    learner.load_policy(arrays)
    for r in range(13):
        speeds = learner.begin_episode(np.array([RHO[r] - 10.0, 20.0, -28.0]), 0.0, 0.0, False)
        # rho: the table at (rho, 0, 0); full (the original's test): at the observed cells
        assert speeds[0] == SPEEDS["vx"][(r if lookup == "rho" else r + 1) % 17]


def test_an_imported_policy_is_tested_by_a_job(tmp_path, compose_config, capsys):
    mat = save_results(tmp_path / "resultsFull.mat", *tables())
    out = tmp_path / "nash.npz"
    assert importer.main([str(mat), "-o", str(out), "--method", "nash_optimistic", "--origin", "a test"]) == 0
    printed = capsys.readouterr().out
    assert "vx     greedy at gamma = phi = 0" in printed and f"evaluate.policy={out}" in printed
    arrays, meta = load_policy(out)
    assert sorted(arrays) == ["W", "fspec", "grids", "n_actions"]  # a trained run's tables, no statistics
    imp = meta["imported"]
    assert imp["sha256"] == hashlib.sha256(mat.read_bytes()).hexdigest() and imp["source"] == str(mat.resolve())
    assert imp["variables"] == {"vx": "results.Qok_x", "vy": "results.Qok_y", "vtheta": "results.Qok_rot"}
    assert imp["origin"] == "a test" and "i_rho * 49 + i_gamma * 7 + i_phi" in imp["mapping"]
    assert meta["config"]["transfer"]["name"] == "nash" and meta["method"] == "NASh optimistic"
    assert out.with_suffix(".yaml").exists()

    cfg = compose_config("method=nash_optimistic", *QUICK, f"evaluate.policy={out}")
    record = Job(cfg, tmp_path / "job").run()
    assert record["status"] == "ok" and record["scores"] == {} and record["rows"] == 3
    df = load_table(tmp_path / "job" / "episodes.parquet")
    assert list(df["phase"].unique()) == ["test"] and list(df["run"].unique()) == [0]
    assert list(df["trained_on"].unique()) == [importer.TRAINED_ON] and list(df["simulator"].unique()) == ["kinematic"]
    assert not (tmp_path / "job" / "policies").exists()  # nothing trained


def _error(capsys, *argv):
    assert importer.main([str(a) for a in argv]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("dribble-import: error: ") and "\n" not in err
    return err


def test_the_importer_refuses_what_is_not_an_original_table(tmp_path, capsys):
    qx, qy, qrot = tables()
    out = tmp_path / "p.npz"
    small = save_results(tmp_path / "small.mat", qx[:13], qy, qrot)
    err = _error(capsys, small, "-o", out)
    assert "small.mat" in err and "'results.Qok_x'" in err and "13 x 17" in err and "expected 637 x 17" in err
    scipy.io.savemat(tmp_path / "two.mat", {"results": {"Qok_x": qx, "Qok_y": qy}})
    err = _error(capsys, tmp_path / "two.mat", "-o", out)
    assert "two.mat" in err and "no variable 'results.Qok_rot'" in err and "Qok_x, Qok_y" in err
    (tmp_path / "text.mat").write_text("not a MATLAB file\n")
    assert "text.mat: not a MATLAB .mat file" in _error(capsys, tmp_path / "text.mat", "-o", out)
    assert "missing.mat: no such file" in _error(capsys, tmp_path / "missing.mat", "-o", out)
    qrot[4, 2] = np.nan
    err = _error(capsys, save_results(tmp_path / "nan.mat", qx, qy, qrot), "-o", out)
    assert "'results.Qok_rot' holds 1 non-finite values" in err
    err = _error(capsys, small, "-o", out, "--var", "results.Qok_y,results.Qok_rot")
    assert "2 variables given" in err and "takes 3" in err
    wide = save_results(tmp_path / "wide.mat", *tables(), feature_min=[0, -50, -50])
    assert "results.feature_min is [0.0, -50.0, -50.0]; expected [0, -30, -30]" in _error(capsys, wide, "-o", out)
    err = _error(capsys, small, "-o", out, "--learner", "rl_flc", "--method", "nash_optimistic")
    assert "its learner is decentralized, not --learner=rl_flc" in err
    assert not out.exists()


def test_a_mat_that_inflates_past_the_bound_is_refused_before_it_is_read(tmp_path, capsys, monkeypatch):
    qx, qy, qrot = tables()
    fine = save_results(tmp_path / "fine.mat", qx, qy, qrot)
    scipy.io.savemat(tmp_path / "bomb.mat", {"results": {"Qok_x": qx, "pad": np.zeros((1000, 1000))}},
                     do_compression=True)  # 8 MB of zeros in a file of a few kB
    assert (tmp_path / "bomb.mat").stat().st_size < 100_000
    assert importer.decompressed_size(tmp_path / "bomb.mat", 2**40) > 8_000_000
    assert importer.decompressed_size(tmp_path / "bomb.mat", 2**20) <= 2**20 + 2**16  # it stops at the bound
    monkeypatch.setattr(importer, "MAX_MAT_BYTES", 4 * 2**20)
    loads = []
    monkeypatch.setattr(scipy.io, "loadmat", lambda *a, **k: loads.append(a) or {})
    err = _error(capsys, tmp_path / "bomb.mat", "-o", tmp_path / "p.npz")
    assert "bomb.mat: decompresses to more than 4 MB" in err and loads == []
    monkeypatch.undo()
    assert importer.decompressed_size(fine, 2**40) < 2**20  # the authors' layout is far below it


def test_without_scipy_the_importer_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    mat = save_results(tmp_path / "results.mat", *tables())
    monkeypatch.setitem(sys.modules, "scipy", None)
    monkeypatch.setitem(sys.modules, "scipy.io", None)
    assert "pip install 'dribble-rl[import]'" in _error(capsys, mat, "-o", tmp_path / "p.npz")


def test_the_help_names_the_layout(capsys):
    with pytest.raises(SystemExit) as e:
        importer.main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "i_rho * 49 + i_gamma * 7 + i_phi" in text and "evaluate.policy" in text


def test_evaluate_policy_is_checked_before_any_episode(tmp_path, compose_config):
    mat = save_results(tmp_path / "results.mat", *tables())
    policy = tmp_path / "p.npz"
    assert importer.main([str(mat), "-o", str(policy)]) == 0
    cases = [
        ((f"evaluate.policy={tmp_path / 'none.npz'}",), "there is no such file"),
        ((f"evaluate.policy={mat}",), "a readable dribble policy file"),
        (("method=rl_flc", f"evaluate.policy={policy}"), "a policy of this job's learner rl_flc"),
        (("profile=paper", f"evaluate.policy={policy}"), "'W': shape [3, 637, 17] in the file"),
        (("learner=source_only", f"evaluate.policy={policy}"), "null with learner source_only"),
        ((f"evaluate.policy={policy}", "evaluate.enabled=false"), "null unless evaluate.enabled=true"),
    ]
    for overrides, expected in cases:
        cfg = compose_config(*QUICK, *overrides)
        with pytest.raises(ConfigError) as e:
            Job(cfg, tmp_path / "job")
        assert str(e.value).startswith("evaluate.policy=") and expected in str(e.value), str(e.value)


@pytest.mark.parametrize("spoil, expected", [
    (lambda w: np.where(np.arange(w.size).reshape(w.shape) == 5, np.nan, w), "finite tables ('W' holds 1 NaN"),
    (lambda w: w.astype(complex) + 1j, "tables of real numbers ('W' is complex128 in the file"),
    (lambda w: w > 0, "tables of real numbers ('W' is bool in the file"),
])
def test_an_evaluate_policy_with_unusable_values_is_refused_before_any_episode(tmp_path, compose_config, spoil,
                                                                                 expected):
    from dribble.results import load_policy, save_policy

    mat = save_results(tmp_path / "results.mat", *tables())
    policy = tmp_path / "p.npz"
    assert importer.main([str(mat), "-o", str(policy)]) == 0
    arrays, meta = load_policy(policy)
    save_policy(tmp_path / "spoiled.npz", {**arrays, "W": spoil(arrays["W"])}, meta)
    with pytest.raises(ConfigError) as e:
        Job(compose_config(*QUICK, f"evaluate.policy={tmp_path / 'spoiled.npz'}"), tmp_path / "job")
    assert str(e.value).startswith("evaluate.policy=") and expected in str(e.value), str(e.value)
    assert not (tmp_path / "job").exists()  # refused before any episode or file


def test_a_reimported_policy_is_another_job(tmp_path, compose_config):
    from dribble.store import job_key

    policy = tmp_path / "p.npz"
    policy.write_bytes(b"first")
    cfg = compose_config("evaluate.enabled=true", f"evaluate.policy={policy}")
    before = job_key(cfg)
    policy.write_bytes(b"second")  # the same path, other tables
    assert job_key(cfg) != before


def test_dribble_import_refuses_a_table_that_is_not_real_numbers(tmp_path, capsys):
    qx, qy, _ = tables()
    mat = save_results(tmp_path / "results.mat", qx, qy, np.ones((637, 17)) * (1 + 1j))
    assert importer.main([str(mat), "-o", str(tmp_path / "p.npz")]) != 0
    err = capsys.readouterr().err
    assert "'results.Qok_rot' is not a numeric table (MATLAB class complex128)" in err
    assert not (tmp_path / "p.npz").exists()


def test_dribble_import_never_replaces_a_policy_file_unless_forced(tmp_path, capsys):
    mat = save_results(tmp_path / "results.mat", *tables())
    out = tmp_path / "p.npz"
    assert importer.main([str(mat), "-o", str(out)]) == 0
    before = out.read_bytes()
    other = save_results(tmp_path / "other.mat", *tables(seed=1))
    capsys.readouterr()
    assert importer.main([str(other), "-o", str(out)]) == 1
    assert capsys.readouterr().err.strip() == (f"dribble-import: error: {out} exists; choose another -o, or --force "
                                               "to replace it")
    assert out.read_bytes() == before
    assert importer.main([str(other), "-o", str(out), "--force"]) == 0 and out.read_bytes() != before


def test_dribble_import_into_a_folder_it_cannot_write_is_one_line(tmp_path, capsys):
    mat = save_results(tmp_path / "results.mat", *tables())
    (tmp_path / "a_file").write_text("")  # a folder that cannot be made (root may write anywhere else)
    assert importer.main([str(mat), "-o", str(tmp_path / "a_file" / "p.npz")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dribble-import: error: cannot write ")
