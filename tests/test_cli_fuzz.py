"""Fuzzing the command line: a malformed override makes ``dribble`` fail with a message, never a traceback.

Each example runs the real command in a subprocess (a few seconds), so the examples are few and not
shrunk. Fast settings come last on the command line and win, so an override that happens to be
valid finishes at once (one episode, one run, no figures, no store).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import Phase, assume, example, given, settings
from hypothesis import strategies as st

pytestmark = pytest.mark.slow

QUICK = ["learner.episodes=1", "runs=1", "figures=false", "store=null", "evaluate.episodes=1",
         "evaluate.window=[1,1]"]
KEYS = ["learner.alpha", "learner.episodes", "learner.lam", "learner.state.rho", "learner.state.rho.n",
        "learner.actions.vx.min", "learner.features", "simulator.noise", "simulator.dmax_fraction", "simulator.vmax",
        "q_init.value", "transfer.spread", "source.k_rho", "seed", "chunk", "engine", "label", "evaluate.enabled",
        "fitness.t_dp_max", "fitness.thresholds", "nosuch", "learner.nosuch", "simulator._target_",
        "learner.state._target_"]
GROUPS = ["simulator", "learner", "q_init", "transfer", "source", "profile", "experiment", "method", "nosuch_group"]
ODD_VALUES = ["", "null", "true", "nan", "inf", "-inf", "1e400", "-0", "[]", "{}", "[1,2", "{a:", "${", "}",
              "${oc.env:DRIBBLE_FUZZ_UNSET}", "${nosuch}", "${oc.decode:'[1'}", "'quoted'", '"open', "a,b", "[1,[2]]",
              "{a: {b: 1}}", "x y", "=", "==", "\\", "glob(*)", "range(3)", "choice(a,b)", "interval(0,1)",
              "tag(x, 1)", "sort([3,1])", "os.system", "${now:%Y}", "0.5", "2", "-1", "nosuch"]

values = st.one_of(st.sampled_from(ODD_VALUES), st.integers(-10**9, 10**9).map(str),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=12))
key_value = st.builds("{}{}={}".format, st.sampled_from(["", "+", "++", "~"]), st.sampled_from(KEYS), values)
group_choice = st.builds("{}={}".format, st.sampled_from(GROUPS), values)
override = st.one_of(key_value, group_choice, st.text(min_size=1, max_size=30))


def dribble_command() -> list[str]:
    script = Path(sys.executable).with_name("dribble")
    found = str(script) if script.exists() else shutil.which("dribble")
    assert found, "the dribble command is not installed"
    return [found]


def harmless(arg: str) -> bool:
    """Overrides only (no flags), nothing that moves Hydra's own output, no whole experiment."""
    return not (arg.startswith("-") or "\x00" in arg or "hydra" in arg.lower()
                or arg.split("=")[0].lstrip("+~") in ("experiment", "method") and "nosuch" not in arg)


@settings(max_examples=25, deadline=None, phases=[Phase.explicit, Phase.generate], database=None)
@given(args=st.lists(override, min_size=1, max_size=3))
@example(args=["learner=[1"])
@example(args=["seed=${oc.env:DRIBBLE_FUZZ_UNSET}"])
@example(args=["~learner"])
@example(args=["+simulator._target_=os.system"])
@example(args=["learner.alpha=0.1,0.2"])
@example(args=["experiment=nosuch", "method=nosuch"])
def test_malformed_overrides_fail_with_a_message(tmp_path_factory, args):
    assume(all(harmless(a) for a in args))
    root = tmp_path_factory.mktemp("fuzz")
    env = {k: v for k, v in os.environ.items() if k not in ("HYDRA_FULL_ERROR", "DRIBBLE_FULL_ERROR")}
    env.pop("DRIBBLE_FUZZ_UNSET", None)
    out = subprocess.run(dribble_command() + args + QUICK + [f"hydra.run.dir={root / 'job'}"], cwd=root, env=env,
                         stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=180)
    shown = f"dribble {' '.join(args)}\n--- stdout\n{out.stdout}\n--- stderr\n{out.stderr}"
    assert "Traceback" not in out.stderr and "Traceback" not in out.stdout, shown
    if out.returncode == 0:  # a valid override: the job ran to the end
        assert json.loads((root / "job" / "job.json").read_text())["status"] == "ok", shown
    else:
        lines = [line for line in out.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("dribble: error: "), shown
