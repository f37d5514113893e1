"""Lock-step differential harness: the original's learning code (in Octave) and dribble's reference
path on the same random draws (issue 23, docs/differential.md).

The original is run from the user's own clone of ``dleottau/Thesis-DRL`` at a given commit (never
copied into this repository): its files are exported to a scratch directory, ``mov.c`` is built
with ``mkoctfile --mex``, and ``octave/diff_run.m`` runs ``Dribbling2d`` with stand-ins for
``rand``, ``randn``, ``randi`` (every draw recorded in call order, with the line of ``Episode.m``
it came from) and for the plotting calls (no-ops; ``drawnow`` reads each episode's statistics and
the Q tables). dribble then learns the same episodes on its reference path with scripted
generators (:class:`ScriptedStream`) that serve those draws, and the two are compared per step
(state, the three actions, rewards), per episode (statistics) and by their Q tables.

    python tools/differential/harness.py --original ~/Thesis-DRL --method dl_zeros --episodes 50
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OCTAVE_DIR = HERE / "octave"


@dataclass(frozen=True)
class Method:
    """A method as the original's RUN_SCRIPT.m sets it up, and as dribble composes it."""

    name: str
    commit: str
    noise: float
    transfer: int  # conf.TRANSFER: 0 learns from scratch, 1 transfers
    q_init: float
    nash: int
    dribble: tuple[str, ...]  # Hydra overrides
    stored: str | None = None  # the test protocol (TRANSFER -1): the results file whose tables it loads

    @property
    def test(self) -> bool:
        return self.transfer < 0


METHODS = {
    "dl_zeros": Method("dl_zeros", "55c524f", 0.05, 0, 0.0, 0, ("method=dl_zeros",)),
    "cosh_pessimistic": Method("cosh_pessimistic", "9616eb8", 0.1, 1, -5.0, 0, ("method=cosh_pessimistic",)),
    "nash_optimistic": Method("nash_optimistic", "58ce140", 0.1, 1, 5.0, 1, ("method=nash_optimistic",)),
    # the test protocol as RUN_SCRIPT.m is committed at these commits: 100 episodes at NOISE 0.15,
    # epsilon 0, no update, p decaying over the 100 episodes, on the tables Dribbling2d loads
    "cosh_pessimistic_test": Method("cosh_pessimistic_test", "9616eb8", 0.15, -1, -5.0, 0,
                                    ("method=cosh_pessimistic",), "resultsFull_Learn_CoSh-TD-RL-Qi5.mat"),
    "nash_optimistic_test": Method("nash_optimistic_test", "58ce140", 0.15, -1, 5.0, 1,
                                   ("method=nash_optimistic",), "resultsFull_Learn_NASh-TD-RL-Qi5.mat"),
}
TEST_EPISODES = 100  # the test protocol's conf.episodes, also its schedule
# dribble's update as the original writes it: every trace kept (no cutoff), updated eagerly
EXACT = ("learner.trace_cutoff=0.0", "learner.trace_update=eager")

# the original's record (octave/diff_record.m): columns of rec and of snap
R_EP, R_KIND, R_LINE, R_BELOW, R_N, R_V = 0, 1, 2, 3, 4, 5
RAND, RANDN, RANDI = 1, 2, 3
DIRECT, E_GREEDY, P_SOURCE = 0, 1, 2
S_EP, S_STEP, S_ACT, S_R, S_OBS, S_S, S_TRUE, S_V, S_P, S_B, S_BV, S_BD, S_F = 0, 1, 2, 5, 8, 11, 12, 15, 18, 21, 23, 24, 25


# -- the original, in Octave -------------------------------------------------------------------

def export_commit(clone: Path, commit: str, dest: Path) -> None:
    """The clone's files at ``commit`` into ``dest`` (git archive; works on a bare or a normal clone)."""
    dest.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(clone), "archive", commit], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)


def run_original(clone: Path, method: Method, episodes: int, save_eps: list[int], seed: int, work: Path,
                 commit: str | None = None, schedule: int = 2000) -> Path:
    """Learn ``episodes`` episodes with the original's code (schedule of ``schedule`` episodes); the MAT-file."""
    src = work / f"original-{commit or method.commit}"
    if src.exists():
        shutil.rmtree(src)
    export_commit(clone, commit or method.commit, src)
    subprocess.run(["mkoctfile", "--mex", "mov.c"], cwd=src, check=True, capture_output=True)
    out = work / f"{method.name}-{episodes}.mat"
    eps = "[" + " ".join(str(e) for e in save_eps) + "]"
    call = (f"warning('off', 'all'); addpath('{OCTAVE_DIR}'); "
            f"diff_run('{out}', {schedule}, {episodes}, {method.noise}, {method.transfer}, {method.q_init}, "
            f"{method.nash}, {seed}, {eps});")
    res = subprocess.run(["octave", "--no-gui", "--no-window-system", "--quiet", "--eval", call], cwd=src,
                         capture_output=True, text=True)
    if not out.exists():
        raise RuntimeError(f"octave failed:\n{res.stdout}\n{res.stderr}")
    return out


def stored_tables(clone: Path, method: Method) -> list[np.ndarray]:
    """The three Q tables (vx, vy, vtheta) the original's test protocol loads (``results.Qok_*``)."""
    import io

    from scipy.io import loadmat
    blob = subprocess.run(["git", "-C", str(clone), "show", f"{method.commit}:{method.stored}"], check=True,
                          capture_output=True).stdout
    res = loadmat(io.BytesIO(blob), squeeze_me=True, struct_as_record=False)["results"]
    return [np.asarray(getattr(res, f"Qok_{a}"), dtype=float) for a in ("x", "y", "rot")]


def load_original(path: Path) -> dict:
    from scipy.io import loadmat
    d = loadmat(str(path))
    return {"rec": d["rec"], "snap": d["snap"], "stats": d["stats"],
            "q_eps": [int(e) for e in np.atleast_1d(d["q_eps"].ravel())], "Q": d["Q"]}


# -- the draws, as dribble consumes them ---------------------------------------------------------

@dataclass
class Block:
    """The draws of one unit of consumption: a world reset or step, or one agent's decision.

    ``uniform`` and ``normal`` are served in order to ``random()`` and ``standard_normal()``;
    ``normal_if`` (NASh) picks the normal by the branch dribble took after its first uniform."""

    what: str
    uniform: list = field(default_factory=list)
    normal: list = field(default_factory=list)
    randi: int | None = None  # the original's random action (0-based), to check dribble's
    neutral: int = 0  # draws dribble makes that the original does not, served as neutral values
    normal_if: tuple | None = None  # (beta, normal of the source branch, normal of the own branch)
    used_u: int = 0
    used_n: int = 0


class ScriptedStream:
    """A generator behind the interface the run's streams offer (``random``, ``standard_normal``,
    ``uniform``, ``normal``, ``integers``), serving recorded draws block by block. ``next_block``
    is called by the wrappers at the start of each world reset/step and each agent's decision."""

    def __init__(self, blocks: list[Block], name: str):
        self.blocks, self.name = blocks, name
        self.i = -1
        self.errors: list[str] = []

    @property
    def block(self) -> Block:
        return self.blocks[self.i]

    def next_block(self, what: str) -> None:
        self.i += 1
        if self.i >= len(self.blocks):
            raise RuntimeError(f"{self.name}: dribble asks for a {what} beyond the original's draws")
        if not self.block.what.startswith(what):
            raise RuntimeError(f"{self.name}: block {self.i} is the original's {self.block.what}, dribble's {what}")

    def random(self, size=None):
        if size is not None:
            return np.array([self.random() for _ in range(int(np.prod(size)))]).reshape(size)
        return self._next("uniform", "used_u")

    def _next(self, kind: str, used: str) -> float:
        """The block's next recorded draw of ``kind`` (its ``uniform`` or ``normal`` list; ``used`` counts them)."""
        b = self.block
        values, n = getattr(b, kind), getattr(b, used)
        if n >= len(values):
            raise RuntimeError(f"{self.name}: dribble draws {kind} #{n + 1} in {b.what}; the original drew {len(values)}")
        setattr(b, used, n + 1)
        return float(values[n])

    def standard_normal(self, size=None):
        if size is not None:
            return np.array([self.standard_normal() for _ in range(int(np.prod(size)))]).reshape(size)
        b = self.block
        if b.normal_if is not None and b.used_n == 0:
            beta, n_src, n_own = b.normal_if
            if b.used_u == 0:
                raise RuntimeError(f"{self.name}: a NASh normal before the sharing draw in {b.what}")
            b.used_n = 1
            return float(n_src if b.uniform[0] < beta else n_own)
        return self._next("normal", "used_n")

    def uniform(self, low=0.0, high=1.0, size=None):
        return low + (high - low) * self.random(size)

    def normal(self, loc=0.0, scale=1.0, size=None):
        return loc + scale * self.standard_normal(size)

    def integers(self, low, high=None, size=None):
        raise RuntimeError(f"{self.name}: integers() is not scripted (dribble's selection draws uniforms)")


def decision_lines(rec: np.ndarray) -> dict[int, list[int]]:
    """The Episode.m lines of the agents' decisions, per kind (first choice, later ones), in agent order."""
    out = {}
    for below in (E_GREEDY, P_SOURCE):
        out[below] = sorted({int(r[R_LINE]) for r in rec if r[R_BELOW] == below})
    return out


def build_blocks(orig: dict, method: Method, eps: np.ndarray) -> tuple[list[Block], list[Block]]:
    """The original's draws cut into dribble's units of consumption, in dribble's order.

    World: a reset block (the original draws only the kick's randn(2,1) before the first decision;
    dribble's reset also runs the walk engine and perception, so it gets the neutral 0 and 0.5, which
    reproduce the original's noiseless start) and one block per step (actuation randn, the kick's
    randn(2,1), drawn every step, used only in a push, and perception rand).
    Agents: one block per decision; the draws reordered to the order dribble's ``selection.select``
    makes them (CoSh and NASh draw the sharing test first), the original's unused ones dropped."""
    rec = orig["rec"]
    lines = decision_lines(rec)
    world, agents = [], []
    after_step = []  # per agent block: the world steps of its episode before it
    steps_of = {}  # episode: its world steps so far
    i, n = 0, len(rec)
    while i < n:
        r = rec[i]
        ep = int(r[R_EP])
        if r[R_LINE] == 0:
            raise RuntimeError(f"a draw outside Episode.m (record {i})")
        if r[R_BELOW] == DIRECT:
            j = i
            while j < n and rec[j][R_BELOW] == DIRECT and rec[j][R_EP] == ep:
                j += 1
            seg = rec[i:j]
            first = not world or world[-1].what.split(":")[1] != str(ep)
            if first:  # the reset: one randn(2,1)
                assert len(seg) == 1 and seg[0][R_KIND] == RANDN and seg[0][R_N] == 2, seg
                world.append(Block(f"reset:{ep}", uniform=[0.5], normal=[0.0, *seg[0][R_V:R_V + 2]], neutral=2))
                # a reset directly followed by a step's draws cannot happen: decisions come between
            else:
                kinds = [int(s[R_KIND]) for s in seg]
                assert kinds == [RANDN, RANDN, RAND], (i, kinds)
                world.append(Block(f"step:{ep}", uniform=[seg[2][R_V]],
                                   normal=[seg[0][R_V], seg[1][R_V], seg[1][R_V + 1]]))
                steps_of[ep] = steps_of.get(ep, 0) + 1
            i = j
            continue
        below, line = int(r[R_BELOW]), int(r[R_LINE])
        j = i
        while j < n and rec[j][R_BELOW] == below and rec[j][R_LINE] == line:
            j += 1
        seg = rec[i:j]
        agent = lines[below].index(line)
        agents.append(agent_block(seg, below, agent, ep, method, eps[ep - 1]))
        after_step.append(steps_of.get(ep, 0))
        i = j
    if method.test:
        # the original chooses the next actions after an episode's last step (to bootstrap, an update
        # the test protocol then skips); dribble's frozen learner does not choose there
        agents = [b for b, k in zip(agents, after_step) if k < steps_of.get(int(b.what.split(":")[1]), 0)]
    return world, agents


def agent_block(seg: np.ndarray, below: int, agent: int, ep: int, method: Method, beta: float) -> Block:
    kinds = [int(s[R_KIND]) for s in seg]
    what = f"decision:{ep}:{agent}"
    if below == E_GREEDY or method.transfer == 0 or method.nash == 0:
        # e_greedy_selection: rand [randi]; inside p_source_selection_FLC it is followed by the sharing rand
        u_eps = seg[0][R_V]
        assert kinds[0] == RAND, kinds
        rest = kinds[1:]
        act = []
        randi = None
        if rest and rest[0] == RANDI:
            act = [seg[1][R_V]]  # the first uniform randi drew
            randi = int(seg[1][R_V + 2]) - 1
            rest = rest[1:]
        if below == E_GREEDY:
            assert not rest, kinds
            return Block(what, uniform=[u_eps, *act], randi=randi)
        assert rest == [RAND], kinds
        u_share = seg[-1][R_V]
        if method.transfer == 0:  # DL: p = 0, the sharing rand is drawn and never matters
            return Block(what, uniform=[u_eps, *act], randi=randi)
        return Block(what, uniform=[u_share, u_eps, *act], randi=randi)
    # NASh at 58ce140: randn (source), randn (own, around the greedy action), rand (sharing)
    assert kinds == [RANDN, RANDN, RAND], kinds
    return Block(what, uniform=[seg[2][R_V]], normal_if=(beta, seg[0][R_V], seg[1][R_V]))


# -- dribble, on the scripted draws ----------------------------------------------------------------

class WorldProxy:
    """The simulator, opening a world block at each reset and step.

    With ``snaps`` (``--resync``), every step starts from the original's world after the previous
    step (robot pose and speed, ball position, speed and direction, as the original's snapshot holds
    them), so the rounding of the two geometries cannot accumulate: each step then differs from the
    original's by one step's rounding, and what is compared is the learning rules."""

    def __init__(self, sim, stream: ScriptedStream, snaps: dict | None = None, episode: list | None = None):
        self.sim, self.stream = sim, stream
        self.snaps, self.episode = snaps, episode

    def reset(self, **kw):
        self.stream.next_block("reset")
        return self.sim.reset(**kw)

    def step(self, speeds):
        self.stream.next_block("step")
        if self.snaps is not None:
            self.resync(self.snaps.get((self.episode[0], self.sim.steps)))
        return self.sim.step(speeds)

    def resync(self, o) -> None:
        if o is None:  # past the original's steps: the episode lengths differ, compare() reports it
            return
        w = self.sim.world
        w[0:2] = o[S_P:S_P + 2]
        w[2] += wrap(o[S_P + 2] - w[2])  # the original never wraps theta; dribble keeps its own turn
        w[3:6] = o[S_V:S_V + 3]
        w[6:8] = o[S_B:S_B + 2]
        w[8] = o[S_BV]
        w[9] += wrap(o[S_BD] - w[9])

    def __getattr__(self, name):
        return getattr(self.sim, name)


class TransferProxy:
    """The learner's transfer, opening an agent block at each decision."""

    def __init__(self, transfer, stream: ScriptedStream):
        self.transfer, self.stream = transfer, stream

    def select(self, q, src, eps, beta, first, rng):
        self.stream.next_block("decision")
        a = self.transfer.select(q, src, eps, beta, first, rng)
        b = self.stream.block
        if b.randi is not None and b.used_u >= len(b.uniform) and b.uniform and int(a) != b.randi:
            self.stream.errors.append(f"{b.what}: dribble's random action {int(a)} from u={b.uniform[-1]!r}, "
                                      f"the original's randi gave {b.randi}")
        return a

    def __getattr__(self, name):
        return getattr(self.transfer, name)


def original_schedule(episodes: int, factor: float = 8.0) -> np.ndarray:
    """eps (= p) of each episode as Dribbling2d computes it: 1, then epsilon0 * exp(-i * epsDec)."""
    eps_dec = -math.log(0.05) * 1 / (episodes / factor)
    return np.array([1.0] + [math.exp(-i * eps_dec) for i in range(1, episodes)])


def run_dribble(method: Method, orig: dict, episodes: int, overrides: tuple[str, ...], schedule: int = 2000,
                resync: bool = False, tables: list[np.ndarray] | None = None):
    """dribble's reference path on the original's draws; per-step rows, per-episode stats, Q tables.
    ``resync``: every step starts from the original's world after the previous one (:class:`WorldProxy`).
    For a test method (``method.test``), ``tables`` are the original's stored tables: dribble imports
    them as ``dribble-import`` does and runs its test protocol (eps 0, frozen, beta decaying by
    ``evaluate.beta_kappa``, checked against the original's p)."""
    sys.path.insert(0, str(HERE.parents[1]))
    from dribble import protocol
    from dribble.bench import compose
    from dribble.importer import build_policy
    from dribble.runner import build
    from dribble.schedules import epsilon

    test = method.test
    if test:
        overrides = (f"simulator.noise={method.noise}", f"evaluate.episodes={schedule}", *overrides)
    cfg = compose([*method.dribble, f"learner.episodes={schedule}", *overrides])
    plugins = build(cfg)
    sim, learner = plugins.simulator, plugins.learner
    p = original_schedule(schedule)
    if test:
        beta = epsilon(schedule, cfg.evaluate.beta_kappa, cfg.evaluate.beta_offset)
        if not np.allclose(beta, p, rtol=1e-6, atol=0.0):
            raise RuntimeError(f"dribble's test beta {beta[:3]}... is not the original's p {p[:3]}...")
        eps = np.zeros(episodes)
        beta = beta[:episodes]
    else:
        eps = beta = p[:episodes]
    world_blocks, agent_blocks = build_blocks(orig, method, p)
    wrng, arng = ScriptedStream(world_blocks, "world"), ScriptedStream(agent_blocks, "agents")
    sim.np_random = wrng
    learner.begin_run(arng)
    if test:
        learner.load_policy(build_policy(tables, learner))
    learner.transfer = TransferProxy(learner.transfer, arng)
    grids = learner.grids
    steps: list[list[float]] = []
    ep_holder = [0]

    def on_step(s, speeds, obs, rewards, info):
        if speeds is None:
            return
        acts = [int(np.argmin(np.abs(grids[i, : learner.n_actions[i]] - speeds[i]))) for i in range(3)]
        w = s.world
        steps.append([ep_holder[0], s.steps, *acts, *rewards, *obs, *info["truth"], *w[3:6], *w[0:3], *w[6:10],
                      float(info["termination"] != "running")])

    snaps = {(int(o[S_EP]), int(o[S_STEP])): o for o in orig["snap"]} if resync else None
    world = protocol.SimulatorWorld(WorldProxy(sim, wrng, snaps, ep_holder), on_step)
    agents = protocol.LearnerAgents(learner)
    out = np.zeros((episodes, protocol.N_STATS))
    tables = {}
    error = None
    for e in range(episodes):
        ep_holder[0] = e + 1
        try:
            protocol.run_episodes(world, wrng, agents, None, eps[e:e + 1], beta[e:e + 1], not test, out[e:e + 1])
        except RuntimeError as err:  # dribble wanted a draw the original did not make: a divergence
            error = f"episode {e + 1}: {err}"
            break
        if e + 1 in orig["q_eps"]:
            tables[e + 1] = np.array(learner.table()[:, :, :17])
    return np.array(steps), out[: e + 1 if error is None else e], tables, error, wrng, arng


# -- the comparison --------------------------------------------------------------------------------

def wrap(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def state_index(obs) -> int:
    """The original's one-hot state (DiscretizeStateDLF), 1-based, of an observed (rho, gamma, phi)."""
    lo, hi, step, div = (0.0, -30.0, -30.0), (600.0, 30.0, 30.0), (50.0, 10.0, 10.0), (49, 7, 1)
    return 1 + sum(int(math.floor((min(max(x, l), h) - l) / s + 0.5)) * d for x, l, h, s, d in zip(obs, lo, hi, step, div))


def compare(orig: dict, mine: np.ndarray, stats: np.ndarray, tables: dict, tol: float = 1e-2,
            state_tol: float = math.inf, drift_tol: float = 1e-6) -> dict:
    """Per step, per episode and Q tables; the first step where the state seen (its cell), the actions,
    the rewards (beyond ``tol``) or the continuous state (beyond ``state_tol``) differ. The continuous
    state differs by rounding from the first step (mov.c and dribble write the geometry differently;
    acos near 0 turns 1e-16 into 1e-8 rad; a push amplifies a difference of the ball's position relative
    to the robot), so ``max_state_diff`` reports it, and ``drift`` the first step where it passes
    ``drift_tol``. By default a divergence is discrete: a different state cell, action, episode length,
    or a reward off by more than ``tol`` (a threshold crossed)."""
    snap = orig["snap"]
    snap = snap[snap[:, S_STEP] > 0]  # the steps (not the episode starts)
    n = min(len(snap), len(mine))
    first = None
    max_state = 0.0
    drift = None
    for k in range(n):
        o, m = snap[k], mine[k]
        if (o[S_EP], o[S_STEP]) != (m[0], m[1]):
            first = {"row": k, "what": "episode/step", "original": o[:2].tolist(), "dribble": m[:2].tolist()}
            break
        acts_o = (o[S_ACT:S_ACT + 3] - 1).astype(int).tolist()
        acts_m = m[2:5].astype(int).tolist()
        d_r = np.abs(o[S_R:S_R + 3] - m[5:8]).max()
        d_obs = np.abs(o[S_OBS:S_OBS + 3] - m[8:11]).max()
        d_true = np.abs(o[S_TRUE:S_TRUE + 3] - m[11:14]).max()
        d_v = np.abs(o[S_V:S_V + 3] - m[14:17]).max()
        d_p = max(np.abs(o[S_P:S_P + 2] - m[17:19]).max(), abs(wrap(o[S_P + 2] - m[19])))
        d_b = max(np.abs(o[S_B:S_B + 3] - m[20:23]).max(), abs(wrap(o[S_BD] - m[23])))
        worst = max(d_obs, d_true, d_v, d_p, d_b)
        max_state = max(max_state, worst)
        if drift is None and worst > drift_tol:
            drift = {"row": k, "episode": int(o[S_EP]), "step": int(o[S_STEP]), "diff": float(worst)}
        why = []
        if acts_o != acts_m:
            why.append(f"actions {acts_o} vs {acts_m}")
        if d_r > tol:
            why.append(f"rewards {o[S_R:S_R + 3].tolist()} vs {m[5:8].tolist()}")
        if worst > state_tol:
            why.append(f"state differs by {worst:.3g}")
        if int(o[S_S]) != state_index(m[8:11]):
            why.append(f"state cell {int(o[S_S])} vs {state_index(m[8:11])}")
        if why:
            first = {"row": k, "episode": int(o[S_EP]), "step": int(o[S_STEP]), "what": "; ".join(why),
                     "original": o.tolist(), "dribble": m.tolist()}
            break
    ost = orig["stats"]
    ne = min(len(ost), len(stats))
    ep_steps = bool(np.array_equal(ost[:ne, 0], stats[:ne, 0]))
    ep_faults = bool(np.array_equal(ost[:ne, 4], stats[:ne, 1]))
    d_rew = float(np.abs(ost[:ne, 1:4] - stats[:ne, 2:5]).max()) if ne else 0.0
    dq = {}
    for j, e in enumerate(orig["q_eps"]):
        if e in tables:
            dq[e] = float(np.abs(orig["Q"][:, :, :, j] - tables[e]).max())
    return {"steps_original": int(len(snap)), "steps_dribble": int(len(mine)), "steps_compared": int(first["row"] if first else n),
            "first_divergence": first, "drift": drift, "max_state_diff": max_state, "episodes_compared": int(ne),
            "episode_steps_equal": ep_steps, "episode_faults_equal": ep_faults, "max_episode_reward_diff": d_rew,
            "max_dQ": dq}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--original", required=True, type=Path, help="a clone of dleottau/Thesis-DRL")
    ap.add_argument("--method", required=True, choices=sorted(METHODS))
    ap.add_argument("--commit", help="the original's commit (default: the method's)")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1, help="Octave's twister seed")
    ap.add_argument("--defaults", action="store_true",
                    help="dribble's default update (trace cutoff 1e-10, lazy) instead of the exact one")
    ap.add_argument("--resync", action="store_true",
                    help="start every step from the original's world after the previous one (the learning "
                         "rules compared without the two geometries' rounding accumulating)")
    ap.add_argument("--work", type=Path, help="scratch directory (default: a temporary one)")
    ap.add_argument("--json", type=Path, help="write the result here")
    ap.add_argument("-o", "--override", action="append", default=[], help="another dribble override")
    a = ap.parse_args(argv)
    method = METHODS[a.method]
    work = a.work or Path(tempfile.mkdtemp(prefix="differential-"))
    save_eps = sorted({1, min(10, a.episodes), a.episodes})
    clone = a.original.expanduser()
    schedule = TEST_EPISODES if method.test else 2000
    if a.episodes > schedule:
        ap.error(f"--episodes {a.episodes}: the {method.name} schedule has {schedule}")
    mat = run_original(clone, method, a.episodes, save_eps, a.seed, work, a.commit, schedule)
    orig = load_original(mat)
    overrides = tuple(a.override) + (() if a.defaults else EXACT)
    stored = stored_tables(clone, method) if method.test else None
    mine, stats, tables, error, wrng, arng = run_dribble(method, orig, a.episodes, overrides, schedule,
                                                         resync=a.resync, tables=stored)
    res = compare(orig, mine, stats, tables)
    res.update(method=method.name, commit=a.commit or method.commit, episodes=a.episodes, seed=a.seed,
               overrides=list(overrides), resync=a.resync, draw_error=error, selection_mismatches=arng.errors[:5],
               world_draws=len(wrng.blocks), agent_decisions=len(arng.blocks))
    text = json.dumps(res, indent=1, default=float)
    if a.json:
        a.json.write_text(text)
    short = {k: v for k, v in res.items() if k != "first_divergence"}
    print(json.dumps(short, default=float))
    fd = res["first_divergence"]
    print("first divergence:", "none" if fd is None else
          {k: v for k, v in fd.items() if k not in ("original", "dribble")})
    if fd is not None:
        print(" original:", np.round(fd["original"], 6).tolist())
        print(" dribble: ", np.round(fd["dribble"], 6).tolist())
    return 0


if __name__ == "__main__":
    sys.exit(main())
