"""SARSA(lambda) with replacing traces and the state features, against hand-worked numbers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from dribble.config import Grid
from dribble_plugins.learners import features as feat
from dribble_plugins.learners import sarsa

ALPHA, GAMMA, LAM, CUTOFF = 0.5, 1.0, 0.9, 1e-4
AGENT = 1  # the middle agent: the other two tables must stay untouched


class Sparse:
    """The fast path's trace list, driven from Python."""

    def __init__(self, n_features, n_actions):
        self.t = sarsa.sparse_traces(3, n_features, n_actions)

    def update(self, W, idx, val, k, a, ad, gl, cutoff):
        sarsa.mark(AGENT, idx, val, k, a, self.t)
        sarsa.apply(AGENT, W, ad, gl, cutoff, self.t)

    def traces(self, shape):
        e = np.zeros(shape)
        t = self.t
        for m in range(t.count[AGENT]):
            e[t.feature[AGENT, m], t.action[AGENT, m]] = t.value[AGENT, m]
        return e


class Dense:
    """The reference path's dense trace array."""

    def __init__(self, n_features, n_actions):
        self.E = np.zeros((3, n_features, n_actions))

    def update(self, W, idx, val, k, a, ad, gl, cutoff):
        sarsa.dense_update(W, self.E, AGENT, idx, val, k, a, ad, gl, cutoff)

    def traces(self, shape):
        return self.E[AGENT]


def onehot(s):
    return np.array([s], dtype=np.int64), np.array([1.0]), 1


def sarsa_step(W, traces, s, a, r, s_next=None, a_next=None, gamma=GAMMA, gl=GAMMA * LAM, cutoff=CUTOFF):
    """delta = r + gamma Q(s', a') - Q(s, a) (no bootstrap when s' is None); then the trace update."""
    idx, val, k = onehot(s)
    target = r
    if s_next is not None:
        i2, v2, k2 = onehot(s_next)
        target += gamma * sarsa.q_value(W, AGENT, i2, v2, k2, a_next)
    delta = target - sarsa.q_value(W, AGENT, idx, val, k, a)
    traces.update(W, idx, val, k, a, ALPHA * delta, gl, cutoff)
    return delta


@pytest.fixture(params=[Sparse, Dense], ids=["sparse", "dense"])
def traces(request):
    return request.param


def test_three_steps_by_hand(traces):
    """Two states, two actions, alpha 0.5, gamma 1, lambda 0.9; the third step revisits (s0, a1).

    1. (s0, a1) r=1 -> (s1, a0): delta = 1;              W01 = 0.5;                     e01 = 0.9
    2. (s1, a0) r=-1 -> (s0, a1): delta = -1 + 0.5 = -0.5; W01 = 0.5 - 0.25*0.9 = 0.275, W10 = -0.25
                                                          e01 = 0.81, e10 = 0.9
    3. (s0, a1) r=2, terminal: delta = 2 - 0.275 = 1.725; e01 replaced by 1 (not 1.81):
       W01 = 0.275 + 0.8625 = 1.1375, W10 = -0.25 + 0.8625*0.9 = 0.52625;  e01 = 0.9, e10 = 0.81
    """
    W = np.zeros((3, 2, 2))
    tr = traces(2, 2)
    assert sarsa_step(W, tr, 0, 1, 1.0, 1, 0) == pytest.approx(1.0)
    assert W[AGENT] == pytest.approx(np.array([[0.0, 0.5], [0.0, 0.0]]))
    assert sarsa_step(W, tr, 1, 0, -1.0, 0, 1) == pytest.approx(-0.5)
    assert W[AGENT] == pytest.approx(np.array([[0.0, 0.275], [-0.25, 0.0]]))
    assert tr.traces((2, 2)) == pytest.approx(np.array([[0.0, 0.81], [0.9, 0.0]]))
    assert sarsa_step(W, tr, 0, 1, 2.0) == pytest.approx(1.725)
    assert W[AGENT] == pytest.approx(np.array([[0.0, 1.1375], [0.52625, 0.0]]))
    assert tr.traces((2, 2)) == pytest.approx(np.array([[0.0, 0.9], [0.81, 0.0]]))
    assert not W[0].any() and not W[2].any()


def test_discount_enters_the_target_and_the_trace_decay(traces):
    W = np.zeros((3, 2, 2))
    W[AGENT, 1, 0] = 2.0
    tr = traces(2, 2)
    # delta = 1 + 0.5 * 2 - 0 = 2; W01 = 0.5 * 2 = 1; e01 = 0.5 * 0.9
    assert sarsa_step(W, tr, 0, 1, 1.0, 1, 0, gamma=0.5, gl=0.5 * LAM) == pytest.approx(2.0)
    assert W[AGENT, 0, 1] == pytest.approx(1.0)
    assert tr.traces((2, 2))[0, 1] == pytest.approx(0.45)


def test_replacing_leaves_the_other_actions_of_the_state(traces):
    W = np.zeros((3, 1, 3))
    tr = traces(1, 3)
    idx, val, k = onehot(0)
    tr.update(W, idx, val, k, 2, 0.0, 0.9, CUTOFF)
    tr.update(W, idx, val, k, 0, 0.0, 0.9, CUTOFF)
    assert tr.traces((1, 3)) == pytest.approx(np.array([[0.9, 0.0, 0.81]]))


def test_traces_below_the_cutoff_are_dropped(traces):
    W = np.zeros((3, 2, 2))
    tr = traces(2, 2)
    gl, cutoff = 0.5, 0.2
    i0, v0, k0 = onehot(0)
    i1, v1, k1 = onehot(1)
    tr.update(W, i0, v0, k0, 0, 1.0, gl, cutoff)  # W00 += 1;               e00 = 0.5
    tr.update(W, i1, v1, k1, 1, 1.0, gl, cutoff)  # W00 += 0.5, W11 += 1;   e00 = 0.25, e11 = 0.5
    tr.update(W, i1, v1, k1, 1, 1.0, gl, cutoff)  # W00 += 0.25, W11 += 1;  e00 = 0.125 -> dropped
    assert W[AGENT] == pytest.approx(np.array([[1.75, 0.0], [0.0, 2.0]]))
    assert tr.traces((2, 2)) == pytest.approx(np.array([[0.0, 0.0], [0.0, 0.5]]))
    tr.update(W, i1, v1, k1, 1, 1.0, gl, cutoff)  # the dropped trace adds nothing any more
    assert W[AGENT, 0, 0] == pytest.approx(1.75)


def test_sparse_trace_list_after_a_drop():
    t = Sparse(2, 2)
    W = np.zeros((3, 2, 2))
    for s, a in ((0, 0), (1, 1), (1, 1)):
        t.update(W, *onehot(s), a, 1.0, 0.5, 0.2)
    tt = t.t
    assert tt.count[AGENT] == 1
    assert (tt.feature[AGENT, 0], tt.action[AGENT, 0]) == (1, 1)  # swapped into the freed slot
    assert tt.position[AGENT, 0, 0] == -1 and tt.position[AGENT, 1, 1] == 0
    sarsa.clear(AGENT, tt)
    assert tt.count[AGENT] == 0 and (tt.position == -1).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sparse_and_dense_traces_agree_bit_for_bit_with_rbf_features(seed):
    """Random transitions over a small RBF grid, so features overlap, recur and fall below the cutoff."""
    rng = np.random.default_rng(seed)
    f = feat.spec("rbf", (Grid(0.0, 600.0, 5), Grid(-30.0, 30.0, 4), Grid(-30.0, 30.0, 4)), 0.5, 3)
    n_f, n_a, k_max = feat.n_features(f), 5, feat.max_active(f)
    W_s, W_d = np.zeros((3, n_f, n_a)), np.zeros((3, n_f, n_a))
    sparse, dense = Sparse(n_f, n_a), Dense(n_f, n_a)
    for _ in range(300):
        obs = rng.uniform([0.0, -40.0, -40.0], [650.0, 40.0, 40.0])
        idx, val = np.zeros(k_max, dtype=np.int64), np.zeros(k_max)
        k = feat.features(f, obs, idx, val)
        a, ad = int(rng.integers(n_a)), float(rng.normal())
        sparse.update(W_s, idx, val, k, a, ad, 0.9 * 0.9, 1e-3)
        dense.update(W_d, idx, val, k, a, ad, 0.9 * 0.9, 1e-3)
    assert np.array_equal(W_s, W_d)
    assert np.array_equal(sparse.traces((n_f, n_a)), dense.traces((n_f, n_a)))
    assert 0 < sparse.t.count[AGENT] < n_f * n_a  # some traces alive, some dropped


def test_q_values_are_the_feature_weighted_sums():
    W = np.arange(3 * 4 * 2, dtype=float).reshape(3, 4, 2)
    idx, val = np.array([1, 3], dtype=np.int64), np.array([0.5, 0.25])
    q = np.zeros(2)
    sarsa.q_values(W, AGENT, idx, val, 2, 2, q)
    expected = 0.5 * W[AGENT, 1] + 0.25 * W[AGENT, 3]
    assert np.array_equal(q, expected)
    assert sarsa.q_value(W, AGENT, idx, val, 2, 1) == expected[1]


# -- features ------------------------------------------------------------------------------

ORIGINAL = (Grid(0.0, 600.0, 13), Grid(-30.0, 30.0, 7), Grid(-30.0, 30.0, 7))
PAPER = (Grid(0.0, 600.0, 13), Grid(-50.0, 50.0, 11), Grid(-50.0, 50.0, 11))


def active(f, obs):
    idx, val = np.zeros(feat.max_active(f), dtype=np.int64), np.zeros(feat.max_active(f))
    k = feat.features(f, np.asarray(obs, dtype=float), idx, val)
    return idx[:k], val[:k]


@pytest.mark.parametrize("obs, cell", [
    ((0.0, -30.0, -30.0), (0, 0, 0)),
    ((600.0, 30.0, 30.0), (12, 6, 6)),
    ((120.0, 4.0, -6.0), (2, 3, 2)),        # nearest centres 100, 0, -10
    ((125.0, 5.0, -5.0), (3, 4, 3)),        # halves round up
    ((1000.0, -90.0, 90.0), (12, 0, 6)),    # outside the grid: the border cell
    ((-10.0, 0.0, 0.0), (0, 3, 3)),
])
def test_onehot_index_of_known_observations(obs, cell):
    f = feat.spec("onehot", ORIGINAL, 0.5, 3)
    assert feat.n_features(f) == 637
    idx, val = active(f, obs)
    i, j, k = cell
    assert list(idx) == [(i * 7 + j) * 7 + k] and list(val) == [1.0]


def test_rbf_at_a_centre_with_three_neighbours():
    f = feat.spec("rbf", PAPER, 0.5, 3)
    assert feat.n_features(f) == 13 * 11 * 11 == 1573
    idx, val = active(f, (100.0, 0.0, 0.0))  # the centre (2, 5, 5)
    assert len(idx) == 27
    got = dict(zip(idx.tolist(), val.tolist()))
    for a in (1, 2, 3):
        for b in (4, 5, 6):
            for c in (4, 5, 6):
                # one grid spacing = 2 sigma: each off-centre dimension gives exp(-2)
                off = (a != 2) + (b != 5) + (c != 5)
                assert got[(a * 11 + b) * 11 + c] == pytest.approx(math.exp(-2.0 * off), rel=1e-12)


def test_rbf_values_off_centre():
    f = feat.spec("rbf", PAPER, 0.5, 3)
    idx, val = active(f, (110.0, 3.0, -4.0))
    got = dict(zip(idx.tolist(), val.tolist()))
    # d = offset / (0.5 * spacing): rho 10/25 = 0.4, gamma 3/5 = 0.6, phi 4/5 = 0.8 from (100, 0, 0)
    assert got[(2 * 11 + 5) * 11 + 5] == pytest.approx(math.exp(-0.5 * (0.4**2 + 0.6**2 + 0.8**2)), rel=1e-12)
    # the centre (150, 10, -10): rho -40/25 = -1.6, gamma -7/5 = -1.4, phi 6/5 = 1.2
    assert got[(3 * 11 + 6) * 11 + 4] == pytest.approx(math.exp(-0.5 * (1.6**2 + 1.4**2 + 1.2**2)), rel=1e-12)


@pytest.mark.parametrize("obs, first", [((0.0, -50.0, 50.0), (0, 0, 8)), ((600.0, 49.0, -12.0), (10, 8, 3)),
                                        ((330.0, 1.0, -1.0), (6, 4, 4))])
def test_rbf_keeps_the_nearest_centres_inside_the_grid(obs, first):
    f = feat.spec("rbf", PAPER, 0.5, 3)
    idx, _ = active(f, obs)
    cells = {(int(i) // 121, int(i) // 11 % 11, int(i) % 11) for i in idx}
    a, b, c = first
    assert cells == {(a + x, b + y, c + z) for x in range(3) for y in range(3) for z in range(3)}


def dense_by_hand(grids, sigma, obs):
    """Every centre's value exp(-d^2 / 2), d in units of sigma * spacing per dimension."""
    per_dim = []
    for g, x in zip(grids, obs):
        centres = np.linspace(g.min, g.max, g.n)
        d = (x - centres) / (sigma * g.step)
        per_dim.append(np.exp(-0.5 * d * d))
    return np.einsum("i,j,k->ijk", *per_dim).ravel()


@pytest.mark.parametrize("obs", [(100.0, 0.0, 0.0), (110.0, 3.0, -4.0), (587.0, -48.0, 33.0), (0.0, 50.0, -50.0)])
def test_truncated_rbf_equals_the_dense_rbf_on_the_kept_centres(obs):
    """Neighbours = grid size is the dense computation; the 3-neighbour form keeps 27 of its values."""
    dense_spec = feat.spec("rbf", PAPER, 0.5, 13)
    d_idx, d_val = active(dense_spec, obs)
    assert len(d_idx) == feat.n_features(dense_spec)  # every centre
    dense = np.zeros(feat.n_features(dense_spec))
    dense[d_idx] = d_val
    assert dense == pytest.approx(dense_by_hand(PAPER, 0.5, obs), rel=1e-12, abs=1e-300)
    idx, val = active(feat.spec("rbf", PAPER, 0.5, 3), obs)
    assert np.array_equal(val, dense[idx])
    assert dense[idx].sum() > 0.99 * dense.sum() > 0.0  # the kept centres hold almost all the mass


# -- the lazy update ---------------------------------------------------------------------------

class Lazy:
    """The lazy update (``learner.trace_update=lazy``), driven from Python: W holds what has been
    written; :meth:`table` adds the pending shares (what the agents read)."""

    def __init__(self, n_features, n_actions):
        self.t = sarsa.sparse_traces(3, n_features, n_actions, lazy=True)

    def update(self, W, idx, val, k, a, ad, gl, cutoff):
        sarsa.lazy_mark(AGENT, W, idx, val, k, a, self.t)
        sarsa.lazy_apply(AGENT, W, ad, gl, cutoff, self.t)

    def table(self, W):
        return sarsa.lazy_table(W, self.t)

    def traces(self, shape):
        e = np.zeros(shape)
        t = self.t
        for m in range(t.count[AGENT]):
            e[t.feature[AGENT, m], t.action[AGENT, m]] = t.value[AGENT, m] * t.scale[AGENT, m] * t.decay[AGENT]
        return e


def lazy_step(W, tr, s, a, r, s_next=None, a_next=None, gl=GAMMA * LAM, cutoff=CUTOFF):
    """:func:`sarsa_step` reading Q through the pending shares."""
    idx, val, k = onehot(s)
    target = r
    if s_next is not None:
        i2, v2, k2 = onehot(s_next)
        target += GAMMA * sarsa.lazy_q_value(W, tr.t, AGENT, i2, v2, k2, a_next)
    delta = target - sarsa.lazy_q_value(W, tr.t, AGENT, idx, val, k, a)
    tr.update(W, idx, val, k, a, ALPHA * delta, gl, cutoff)
    return delta


def test_lazy_update_gives_the_three_steps_by_hand():
    """The hand-worked steps of :func:`test_three_steps_by_hand`, W read with its pending shares."""
    W = np.zeros((3, 2, 2))
    tr = Lazy(2, 2)
    assert lazy_step(W, tr, 0, 1, 1.0, 1, 0) == pytest.approx(1.0)
    assert lazy_step(W, tr, 1, 0, -1.0, 0, 1) == pytest.approx(-0.5)
    assert tr.table(W)[AGENT] == pytest.approx(np.array([[0.0, 0.275], [-0.25, 0.0]]))
    assert lazy_step(W, tr, 0, 1, 2.0) == pytest.approx(1.725)
    assert tr.table(W)[AGENT] == pytest.approx(np.array([[0.0, 1.1375], [0.52625, 0.0]]))
    assert tr.traces((2, 2)) == pytest.approx(np.array([[0.0, 0.9], [0.81, 0.0]]))
    assert not W[AGENT, 1, 0]  # (s1, a0) has not been read or marked since: its share is still pending
    assert not tr.table(W)[0].any() and not tr.table(W)[2].any()


@pytest.mark.parametrize("gl, cutoff", [(0.81, 1e-13), (0.5, 1e-13), (0.99, 1e-10)])
@pytest.mark.parametrize("features", ["onehot", "rbf"])
def test_lazy_and_eager_updates_agree_to_rounding(features, gl, cutoff):
    """Random transitions long enough to rebase the running sum many times (p < 2^-20 after 66, 20
    and 1380 steps): the tables the agents read agree with the eager update's to rounding. (The
    lazy update drops a trace at the first rebase after it fell below the cutoff, so with a cutoff
    this small what it adds past the eager drop is below rounding too.)"""
    rng = np.random.default_rng(0)
    grids = (Grid(0.0, 600.0, 5), Grid(-30.0, 30.0, 4), Grid(-30.0, 30.0, 4))
    f = feat.spec(features, grids, 0.5, 3)
    n_f, n_a, k_max = feat.n_features(f), 5, feat.max_active(f)
    W_e, W_l = np.zeros((3, n_f, n_a)), np.zeros((3, n_f, n_a))
    eager, lazy = Sparse(n_f, n_a), Lazy(n_f, n_a)
    rebased = 0
    for _ in range(3000):
        obs = rng.uniform([0.0, -40.0, -40.0], [650.0, 40.0, 40.0])
        idx, val = np.zeros(k_max, dtype=np.int64), np.zeros(k_max)
        k = feat.features(f, obs, idx, val)
        a, ad = int(rng.integers(n_a)), float(rng.normal())
        eager.update(W_e, idx, val, k, a, ad, gl, cutoff)
        lazy.update(W_l, idx, val, k, a, ad, gl, cutoff)
        rebased += lazy.t.decay[AGENT] == 1.0
    assert rebased >= 2
    table = lazy.table(W_l)
    assert not np.array_equal(table, W_e)  # other roundings ...
    np.testing.assert_allclose(table, W_e, rtol=1e-9, atol=1e-9 * np.abs(W_e).max())  # ... same sums
    # both keep the traces above the cutoff (the lazy one drops them only when it rebases)
    e_eager, e_lazy = eager.traces((n_f, n_a)), lazy.traces((n_f, n_a))
    alive = e_eager > 0
    np.testing.assert_allclose(e_lazy[alive], e_eager[alive], rtol=1e-9)
    assert (e_lazy[~alive] < cutoff / gl ** 70).all()


def test_lazy_update_drops_traces_below_the_cutoff_when_it_rebases():
    """gl = 0.5: p falls below 2^-20 at the 21st step, when every pending share is written and the
    traces below the cutoff go; until then a trace below the cutoff still adds its share."""
    W, tr = np.zeros((3, 2, 2)), Lazy(2, 2)
    tr.update(W, *onehot(0), 0, 1.0, 0.5, 0.2)  # (0, 0): 1, then 0.5, 0.25, 0.125 (< cutoff), ...
    for step in range(2, 21):
        tr.update(W, *onehot(1), 1, 1.0, 0.5, 0.2)
        assert tr.t.count[AGENT] == 2 and tr.t.decay[AGENT] == 0.5 ** step
    assert tr.table(W)[AGENT, 0, 0] == pytest.approx(2.0 - 0.5 ** 19)  # 1 + 0.5 + ... + 0.5^19
    tr.update(W, *onehot(1), 1, 1.0, 0.5, 0.2)  # the 21st step rebases
    assert tr.t.decay[AGENT] == 1.0 and tr.t.count[AGENT] == 1
    assert W[AGENT, 0, 0] == pytest.approx(2.0 - 0.5 ** 20) and tr.t.position[AGENT, 0, 0] == -1
    assert W[AGENT, 1, 1] == pytest.approx(20.0) and tr.traces((2, 2))[1, 1] == 0.5


def test_lazy_reads_are_the_table_it_reports():
    """What a choice reads (lazy_q_values) is, bit for bit, the table a policy stores (lazy_table)."""
    rng = np.random.default_rng(3)
    n_f, n_a = 6, 4
    W, tr = rng.normal(size=(3, n_f, n_a)), Lazy(n_f, n_a)
    for _ in range(50):
        tr.update(W, *onehot(int(rng.integers(n_f))), int(rng.integers(n_a)), float(rng.normal()), 0.9, 1e-6)
    table, q = tr.table(W), np.zeros(n_a)
    for s in range(n_f):
        sarsa.lazy_q_values(W, tr.t, AGENT, *onehot(s), n_a, q)
        assert np.array_equal(q, table[AGENT, s])


def test_lazy_clear_writes_the_pending_shares_first():
    W, tr = np.zeros((3, 2, 2)), Lazy(2, 2)
    tr.update(W, *onehot(0), 1, 1.0, 0.9, 1e-6)
    tr.update(W, *onehot(1), 0, 1.0, 0.9, 1e-6)  # (0, 1) now holds 1 + 0.9, pending
    before = tr.table(W)
    sarsa.lazy_clear(AGENT, W, tr.t)
    assert tr.t.count[AGENT] == 0 and (tr.t.position == -1).all()
    assert np.array_equal(W, before) and W[AGENT, 0, 1] == pytest.approx(1.9)
