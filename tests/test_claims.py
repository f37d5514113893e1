"""Claim verdicts on a synthetic paper sweep with known effects: more runs decide more claims."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dribble import report

# label -> (learner, transfer, q_init, source, final t_DP, %t_FS, rewards x, y, theta); run SDs below
METHODS = {
    "DL pessimistic": ("decentralized", "none", "pessimistic", "best", 60, 20, -0.8, 0.55, 0.25),
    "DL zeros": ("decentralized", "none", "zeros", "best", 58, 18, -0.5, 0.60, 0.30),
    "DL optimistic": ("decentralized", "none", "optimistic", "best", 56, 24, -0.8, 0.55, 0.25),
    "CoSh pessimistic": ("decentralized", "cosh", "pessimistic", "best", 56, 8, 0.3, 0.58, 0.28),
    "CoSh zeros": ("decentralized", "cosh", "zeros", "best", 57, 9, -0.2, 0.55, 0.25),
    "CoSh optimistic": ("decentralized", "cosh", "optimistic", "best", 57, 9, -0.2, 0.55, 0.25),
    "NASh pessimistic": ("decentralized", "nash", "pessimistic", "best", 50, 3, 0.1, 0.50, 0.20),
    "NASh zeros": ("decentralized", "nash", "zeros", "best", 50, 3, 0.1, 0.50, 0.20),
    "NASh optimistic": ("decentralized", "nash", "optimistic", "best", 48, 2, 0.7, 0.56, 0.26),
    "CoSh pessimistic (fast source)": ("decentralized", "cosh", "pessimistic", "fast", 52, 18, -0.3, 0.5, 0.2),
    "NASh optimistic (fast source)": ("decentralized", "nash", "optimistic", "fast", 58, 5, 0.2, 0.5, 0.2),
    "Best source": ("source_only", "none", "zeros", "best", 60, 7, 0, 0, 0),
    "Fast source": ("source_only", "none", "zeros", "fast", 41, 90, 0, 0, 0),
    "Slow source": ("source_only", "none", "zeros", "slow", 94, 0.2, 0, 0, 0),
    "RL-FLC": ("rl_flc", "none", "zeros", "best", 62, 14, 0, 0, 0),
}
TAU = {"none": 500.0, "cosh": 250.0, "nash": 120.0}


def paper_sweep(runs: int, episodes: int, seed: int = 0) -> pd.DataFrame:
    """A sweep table shaped like ``experiment=paper``'s: learning curves that approach each
    method's final values (run-to-run SD 6 s, 6 points, 0.3 reward), and 100 test episodes of every
    trained run near that run's final values (``evaluate.runs=all``), of a source one test."""
    rng, test_rng = np.random.default_rng(seed), np.random.default_rng([seed, 1])
    e = np.arange(1, episodes + 1, dtype=float)
    parts = []
    for job, (label, (learner, transfer, q, src, t_dp, pct, rx, ry, rt)) in enumerate(METHODS.items()):
        base = {"job": job, "method": label, "experiment": "paper", "profile": "original", "simulator": "kinematic",
                "learner": learner, "q_init": q, "transfer": transfer, "source": src, "seed": 0, "noise": 0.1,
                "table2_row": "test"}
        learns = learner != "source_only"
        tested = [(0, t_dp, pct)]  # a source: its one test, as run 0
        if learns:
            shape = np.exp(-e / (TAU.get(transfer, 200.0) * episodes / 2000))[None, :]  # the paper's pace, scaled to K
            cols = {}
            for name, final, start, run_sd, ep_sd in (("t_dp", t_dp, 5.0, 6.0, 4.0), ("pct_t_fs", pct, 60.0, 6.0, 5.0),
                                                      ("reward_x", rx, -1.5, 0.3, 0.2),
                                                      ("reward_y", ry, 1.2 if transfer != "none" else 0.0, 0.3, 0.2),
                                                      ("reward_theta", rt, 1.5 if transfer != "none" else -0.5, 0.3, 0.2)):
                target = final + run_sd * rng.normal(size=(runs, 1))
                cols[name] = target + (start - target) * shape + ep_sd * rng.normal(size=(runs, episodes))
                cols[f"{name}_final"] = target[:, 0]
            cols["t_dp"] = np.clip(cols["t_dp"], 1.0, None)
            cols["pct_t_fs"] = np.clip(cols["pct_t_fs"], 0.0, 100.0)
            tested = list(zip(range(runs), cols.pop("t_dp_final"), cols.pop("pct_t_fs_final")))  # every run tested
            for name in ("reward_x", "reward_y", "reward_theta"):
                cols.pop(f"{name}_final")
            train = pd.DataFrame({k: v.ravel() for k, v in cols.items()})
            train["run"] = np.repeat(np.arange(runs), episodes)
            train["episode"] = np.tile(np.arange(1, episodes + 1), runs)
            parts.append(train.assign(phase="train", **base))
        for run, t_run, pct_run in tested:  # each run's test near its own final values
            draw = rng if run == 0 else test_rng  # run 0's from the one stream, as when only it was tested
            test = pd.DataFrame({"t_dp": np.clip(t_run + 1.5 * draw.normal(size=100), 1, None),
                                 "pct_t_fs": np.clip(pct_run + 2.0 * draw.normal(size=100), 0, 100),
                                 "reward_x": 0.0, "reward_y": 0.0, "reward_theta": 0.0,
                                 "run": run, "episode": np.arange(1, 101)})
            parts.append(test.assign(phase="test", **base))
    df = pd.concat(parts, ignore_index=True)
    df["fitness"] = 0.5 * ((1 - df["t_dp"] / 100) + df["pct_t_fs"] / 100)
    df["steps"] = (df["t_dp"] * 7.5).astype(np.int64)
    df["termination"] = "goal"
    return df


def verdicts(df: pd.DataFrame) -> dict[str, report.Claim]:
    settings = report.Settings(smooth=20, thresholds=(0.12, 0.30))
    configs = report.configurations(df)
    table = report.table2(configs, settings.window, per_row=True)
    fit = report.sweep_fitness(configs, settings)
    training = report.training_table(configs, settings, fit)
    return {c.key: c for c in report.claims(configs, table, training, settings, fit)}


@pytest.fixture(scope="module")
def many():
    return verdicts(paper_sweep(runs=100, episodes=300))


@pytest.fixture(scope="module")
def few():
    return verdicts(paper_sweep(runs=5, episodes=300))


def test_every_claim_has_a_verdict_n_ci_and_test(many):
    assert len(many) >= 20
    for c in many.values():
        assert c.status in ("reproduced", "contradicted", "undecided", "fails by construction", "not checked")
        if c.status in ("reproduced", "contradicted", "undecided"):
            assert c.n and c.ci and c.test, c.key
    assert many["dl_asymptote"].status == "not checked"  # 300 episodes: fewer than the paper's 1500


def test_a_hundred_runs_decide_the_orderings_the_data_were_built_with(many):
    for key in ("best_init_dl", "best_init_nash", "nash_fastest", "reward_x", "transfer_rewards_fall",
                "source_quality_nash", "sources_fast", "sources_slow"):
        assert many[key].status == "reproduced", (key, many[key].ci, many[key].test)
    assert many["best_init_cosh"].status == "reproduced"
    assert many["dl_init_tradeoff"].status == "reproduced"
    # Built with DL zeros faulting more than RL-FLC, but with a run-to-run SD of 6 points the paper's procedure,
    # the best of 5 runs by reward, gives the paper's 10.5 points fewer at the 97th percentile of its
    # distribution: inside the central 95 %, so the paper's row could have come from these runs.
    assert many["drl_vs_rlflc"].status == "reproduced" and "best of 5" in many["drl_vs_rlflc"].ci
    assert all(c.n == 100 for c in many.values() if c.unit == report.RUNS and c.n)


def test_five_runs_leave_several_claims_undecided(few, many):
    undecided = [k for k, c in few.items() if c.status == "undecided"]
    assert len(undecided) >= 3
    assert len(undecided) > sum(c.status == "undecided" for c in many.values())
    for k in undecided:
        assert few[k].verdict.startswith("undecided with 5 runs") or few[k].unit == report.EPISODES
    sized = [few[k] for k in undecided if few[k].needed is not None]
    assert sized and all(c.needed > 5 for c in sized if c.unit == report.RUNS)


def test_summary_lists_every_claim_with_verdict_n_ci_and_test(tmp_path):
    df = paper_sweep(runs=5, episodes=120)
    report.report(df, tmp_path, report.Settings(smooth=20, thresholds=(0.3,)), figures=False)
    text = (tmp_path / "summary.md").read_text()
    assert "| Claim | Verdict | N per group | Statistic [95 % CI] (paper) | Test |" in text
    assert "undecided with 5 runs" in text and "mean ± SE [95 % CI]" in text
    claims = pd.read_csv(tmp_path / "claims.csv")
    assert {"key", "status", "verdict", "n", "statistic_ci", "test", "needed"} <= set(claims.columns)
    assert len(claims) == sum(line.startswith("- **") for line in text.splitlines())


def test_table2_claims_use_the_best_of_5_procedure_with_more_runs_and_the_test_episodes_with_5(few, many):
    for key in ("nash_shorter_than_dl", "nash_shorter_than_cosh", "drl_vs_rlflc"):
        assert few[key].unit == report.EPISODES and few[key].n == 31  # one group of 5: the best runs' episodes
        assert many[key].unit == report.RUNS and many[key].n == 100
        assert "2000 draws of a random group of 5" in many[key].test and "central 95 %" in many[key].test
        assert many[key].status in ("reproduced", "contradicted")


def test_a_registered_claim_is_judged_after_the_papers_and_listed_in_claims_csv():
    # what a plugin package does on import: one definition, under a key of its own
    from dribble.report.claim_registry import ClaimSpec, claim, registered_claims, unregister_claim

    @claim("nash_trains", statement="NASh trains in every run", statistic="runs of Figure 5's NASh",
           test="count", tolerance="at least 2 runs")
    def nash_trains(x, spec: ClaimSpec) -> report.Claim:
        runs = x.picks["NASh"].runs if x.picks["NASh"] is not None else 0
        return report.Claim(spec.statement, report.REPRODUCED if runs >= 2 else report.UNDECIDED, f"{runs} runs",
                            spec.key, runs)

    try:
        assert registered_claims()[-1].key == "nash_trains"
        frame = report.claims_frame(list(verdicts(paper_sweep(runs=3, episodes=60)).values()))
        row = frame.iloc[-1]
        assert (row["key"], row["claim"], row["status"], row["n"]) == ("nash_trains", "NASh trains in every run",
                                                                       "reproduced", 3)
        assert list(frame["key"][:2]) == ["dl_asymptote", "best_init_dl"]  # the paper's claims first, in order
    finally:
        unregister_claim("nash_trains")
    assert "nash_trains" not in {s.key for s in registered_claims()}


def test_a_claim_key_is_declared_once_and_returned_only_as_declared():
    from dribble.report.claim_registry import ClaimError, claim, evaluate_claims, unregister_claim

    with pytest.raises(ClaimError, match="'nash_reach' is already declared by dribble.report.claims_threshold"):
        claim("nash_reach", statement="again")(lambda x, spec: [])
    with pytest.raises(ClaimError, match="'reward_x' is already declared"):
        claim("mine", statement="parts", parts=("reward_x",))(lambda x, spec: [])
    assert "mine" not in _keys()  # refused whole: none of its keys taken

    @claim("data_keyed", statement="a key made from the data")
    def data_keyed(x, spec):
        return report.Claim(spec.statement, report.INFORMATION, "", f"{spec.key}_{len(x.configs)}")

    try:
        with pytest.raises(ClaimError, match="returned key 'data_keyed_0': it declares data_keyed"):
            evaluate_claims(_inputs())
    finally:
        unregister_claim("data_keyed")


def _keys() -> set[str]:
    from dribble.report.claim_registry import registered_claims

    return {k for s in registered_claims() for k in s.keys}


def _inputs():
    from dribble.report.claim_registry import ClaimInputs

    return ClaimInputs({}, pd.DataFrame(), pd.DataFrame(), report.Settings())
