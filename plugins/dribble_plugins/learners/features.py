"""State features of the shared observation (rho, gamma, phi).

``onehot`` (original profile): the nearest cell of a 13 x 7 x 7 grid, one active feature.
``rbf`` (paper profile): Gaussian radial basis functions on a 13 x 11 x 11 grid of centres,
exp(-d^2 / 2) with d the distance to a centre in units of ``sigma * spacing`` per dimension
(a product of three 1-D Gaussians). The fast path keeps only the ``neighbours`` nearest centres
per dimension (3 -> 27 of 1573 features); ``neighbours`` equal to the grid size is the dense
computation. Both paths use this same function, so they agree exactly; the difference of the
truncation from the dense computation is measured by ``dribble.bench`` and stated in the README.

The spec is the named record :class:`FeatureSpec`. Feature index = (i_rho * n_gamma + i_gamma) * n_phi + i_phi.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

ONEHOT, RBF = 0, 1


class FeatureSpec(NamedTuple):
    """The features of the state (rho, gamma, phi): per dimension the grid's size ``n``, first
    point ``lo`` and ``step``; ``sigma`` (RBF width in grid spacings) and ``neighbours`` (RBF centres
    kept per dimension; 1 for onehot)."""

    mode: int
    n: tuple
    lo: tuple
    step: tuple
    sigma: float
    neighbours: int


def spec(kind: str, grids, sigma: float, neighbours: int) -> FeatureSpec:
    """Build the feature spec from three ``Grid`` configs (rho, gamma, phi)."""
    mode = {"onehot": ONEHOT, "rbf": RBF}[kind]
    k = neighbours if mode == RBF else 1  # each dimension keeps min(neighbours, its grid size)
    return FeatureSpec(mode, tuple(int(g.n) for g in grids), tuple(float(g.min) for g in grids),
                       tuple(float(g.step) for g in grids), float(sigma), int(k))


def as_array(f: FeatureSpec) -> np.ndarray:
    """The spec as the float64[12] a policy file stores: mode, n x 3, (min, step) x 3, sigma, neighbours."""
    out = [f.mode, *f.n]
    for lo, step in zip(f.lo, f.step):
        out += [lo, step]
    return np.array(out + [f.sigma, f.neighbours], dtype=np.float64)


def n_features(f: FeatureSpec) -> int:
    return int(f.n[0] * f.n[1] * f.n[2])


@register_jitable
def max_active(f):
    """Active features per observation: 1 (onehot) or the product of the centres kept per dimension."""
    if f.mode == ONEHOT:
        return 1
    k = f.neighbours
    return min(k, f.n[0]) * min(k, f.n[1]) * min(k, f.n[2])


@register_jitable
def nearest(x, lo, step, n):
    i = int(math.floor((x - lo) / step + 0.5))
    if i < 0:
        return 0
    if i > n - 1:
        return n - 1
    return i


@register_jitable
def window(x, lo, step, n, k):
    """First of the k centres nearest to x (symmetric about x for odd and even k), inside the grid."""
    s = int(math.floor((x - lo) / step - (k - 1) / 2.0 + 0.5))
    return min(max(s, 0), n - k)


@register_jitable
def features(f, obs, idx, val):
    """Active features of ``obs`` into ``idx``/``val``; returns how many."""
    n0, n1, n2 = f.n
    lo0, lo1, lo2 = f.lo
    st0, st1, st2 = f.step
    if f.mode == ONEHOT:
        i0 = nearest(obs[0], lo0, st0, n0)
        i1 = nearest(obs[1], lo1, st1, n1)
        i2 = nearest(obs[2], lo2, st2, n2)
        idx[0] = (i0 * n1 + i1) * n2 + i2
        val[0] = 1.0
        return 1
    k0 = min(f.neighbours, n0)
    k1 = min(f.neighbours, n1)
    k2 = min(f.neighbours, n2)
    s0 = window(obs[0], lo0, st0, n0, k0)
    s1 = window(obs[1], lo1, st1, n1, k1)
    s2 = window(obs[2], lo2, st2, n2, k2)
    m = 0
    for a in range(s0, s0 + k0):
        d0 = (obs[0] - (lo0 + a * st0)) / (f.sigma * st0)
        g0 = math.exp(-0.5 * d0 * d0)
        for b in range(s1, s1 + k1):
            d1 = (obs[1] - (lo1 + b * st1)) / (f.sigma * st1)
            g1 = g0 * math.exp(-0.5 * d1 * d1)
            for c in range(s2, s2 + k2):
                d2 = (obs[2] - (lo2 + c * st2)) / (f.sigma * st2)
                idx[m] = (a * n1 + b) * n2 + c
                val[m] = g1 * math.exp(-0.5 * d2 * d2)
                m += 1
    return m
