"""Statistical and reproducibility tests for the counter-based RNG (rheosim.core.rng)."""

import math

import numpy as np
import pytest
from numba import njit
from scipy import special, stats

from rheosim.core.rng import normal_pair, seed_key, threefry2x64, uniform_pair

N_DRAWS = 10**6  # per statistic
KEY = seed_key(20240611)
KEY2 = seed_key(20240612)


@njit(cache=False)
def _normals(key, step0, nsteps, idx0, nidx):
    out = np.empty((nsteps, nidx, 2))
    for s in range(nsteps):
        for i in range(nidx):
            z0, z1 = normal_pair(key, step0 + s, idx0 + i)
            out[s, i, 0] = z0
            out[s, i, 1] = z1
    return out


@njit(cache=False)
def _uniforms(key, step0, nsteps, idx0, nidx):
    out = np.empty((nsteps, nidx, 2))
    for s in range(nsteps):
        for i in range(nidx):
            u0, u1 = uniform_pair(key, step0 + s, idx0 + i)
            out[s, i, 0] = u0
            out[s, i, 1] = u1
    return out


@njit(cache=False)
def _normals_reversed(key, step, nidx):
    """Same draws as _normals(key, step, 1, 0, nidx) but evaluated in reverse order."""
    out = np.empty((nidx, 2))
    for i in range(nidx - 1, -1, -1):
        z0, z1 = normal_pair(key, step, i)
        out[i, 0] = z0
        out[i, 1] = z1
    return out


@njit(cache=False)
def _seed_key_jit(seed):
    return seed_key(seed)


@pytest.fixture(scope="module")
def z():
    """(2 steps, N_DRAWS/2 indices, 2 components) -> 2 * N_DRAWS normals."""
    return _normals(KEY, 1000, 2, 0, N_DRAWS // 2)


def _corr(a, b):
    return float(np.corrcoef(a, b)[0, 1])


# --- the bit generator --------------------------------------------------------------------

# Random123 tests/kat_vectors: "threefry2x64 13 ctr0 ctr1 key0 key1 -> out0 out1"
_KAT13 = [
    ((0, 0, 0, 0), (0xF167B032C3B480BD, 0xE91F9FEE4B7A6FB5)),
    ((2**64 - 1,) * 4, (0xCCDEC5C917A874B1, 0x4DF53ABCA26CEB01)),
    (
        (0x243F6A8885A308D3, 0x13198A2E03707344, 0xA4093822299F31D0, 0x082EFA98EC4E6C89),
        (0xC3AAC71561042993, 0x3FE7AE8801AFF316),
    ),
]


@pytest.mark.parametrize("inp,out", _KAT13)
def test_threefry_known_answers(inp, out):
    got = threefry2x64(*[np.uint64(v) for v in inp])
    assert tuple(int(g) for g in got) == out


# --- normals ------------------------------------------------------------------------------

def test_mean_variance_fourth_moment(z):
    x = z[:, :, 0].ravel()[:N_DRAWS]
    n = x.size
    assert abs(x.mean()) < 5 / math.sqrt(n)
    assert abs(x.var() - 1.0) < 5 * math.sqrt(2.0 / n)
    # E z^4 = 3, Var z^4 = E z^8 - 9 = 105 - 9 = 96
    assert abs(np.mean(x**4) - 3.0) < 5 * math.sqrt(96.0 / n)
    # and for the second component
    y = z[:, :, 1].ravel()[:N_DRAWS]
    assert abs(y.mean()) < 5 / math.sqrt(n)
    assert abs(y.var() - 1.0) < 5 * math.sqrt(2.0 / n)


@pytest.mark.parametrize("component", [0, 1])
def test_kolmogorov_smirnov(z, component):
    x = z[:, :, component].ravel()[:N_DRAWS]
    assert stats.kstest(x, "norm").pvalue > 1e-4


def test_tails_match_gaussian(z):
    """The ziggurat's rare paths (wedges, tail beyond r = 3.654) carry the right mass."""
    x = np.abs(z.ravel())
    n = x.size
    for thr in (2.0, 3.0, 3.6541528853610088, 4.0):
        expected = 2.0 * special.ndtr(-thr) * n
        assert abs((x > thr).sum() - expected) < 5 * math.sqrt(expected), thr
    # binned chi^2 over the whole line, fine bins across the ziggurat layers
    edges = np.concatenate([[-np.inf], np.linspace(-4.5, 4.5, 181), [np.inf]])
    counts, _ = np.histogram(z.ravel(), edges)
    expected = np.diff(special.ndtr(edges)) * n
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    assert stats.chi2.sf(chi2, len(expected) - 1) > 1e-4


def test_uncorrelated(z):
    n = z.shape[1]
    tol = 5 / math.sqrt(n)
    s0 = z[0]
    # the two components of one pair
    assert abs(_corr(s0[:, 0], s0[:, 1])) < tol
    # consecutive steps, same index
    assert abs(_corr(z[0, :, 0], z[1, :, 0])) < tol
    assert abs(_corr(z[0, :, 1], z[1, :, 1])) < tol
    assert abs(_corr(z[0, :, 0], z[1, :, 1])) < tol
    # neighbouring indices, same step
    assert abs(_corr(s0[:-1, 0], s0[1:, 0])) < 5 / math.sqrt(n - 1)
    assert abs(_corr(s0[:-1, 1], s0[1:, 1])) < 5 / math.sqrt(n - 1)
    # squares too (catches dependence in the magnitude that corr(z, z') misses)
    assert abs(_corr(s0[:, 0] ** 2, s0[:, 1] ** 2)) < tol
    assert abs(_corr(z[0, :, 0] ** 2, z[1, :, 0] ** 2)) < tol


def test_deterministic_and_order_independent():
    a = _normals(KEY, 7, 3, 5, 1000)
    b = _normals(KEY, 7, 3, 5, 1000)
    np.testing.assert_array_equal(a, b)
    # from Python, one call at a time
    for s, i in [(0, 0), (2, 17), (1, 999)]:
        assert normal_pair(KEY, 7 + s, 5 + i) == (a[s, i, 0], a[s, i, 1])
    # a different chunking / evaluation order gives the same numbers
    whole = _normals(KEY, 42, 1, 0, 4096)[0]
    chunks = np.concatenate([_normals(KEY, 42, 1, lo, 512)[0] for lo in range(0, 4096, 512)])
    np.testing.assert_array_equal(whole, chunks)
    np.testing.assert_array_equal(whole, _normals_reversed(KEY, 42, 4096))


def test_different_keys_give_different_streams():
    n = 100_000
    a = _normals(KEY, 0, 1, 0, n)[0]
    b = _normals(KEY2, 0, 1, 0, n)[0]
    assert not np.any(a == b)
    assert abs(_corr(a[:, 0], b[:, 0])) < 5 / math.sqrt(n)
    assert abs(_corr(a[:, 1], b[:, 1])) < 5 / math.sqrt(n)
    # also the raw keys 0 and 1 (unscrambled): still unrelated streams
    c = _normals(np.uint64(0), 0, 1, 0, n)[0]
    d = _normals(np.uint64(1), 0, 1, 0, n)[0]
    assert abs(_corr(c[:, 0], d[:, 0])) < 5 / math.sqrt(n)


# --- uniforms -----------------------------------------------------------------------------

def test_uniforms():
    u = _uniforms(KEY, 3, 2, 0, N_DRAWS // 4)
    x = u.ravel()
    n = x.size
    assert np.all(x > 0.0) and np.all(x < 1.0)
    assert abs(x.mean() - 0.5) < 5 * math.sqrt(1 / 12 / n)
    assert abs(x.var() - 1 / 12) < 5 * math.sqrt(1 / 180 / n)  # Var[(u - 1/2)^2] = 1/180
    for c in (0, 1):
        assert stats.kstest(u[:, :, c].ravel(), "uniform").pvalue > 1e-4
    m = u.shape[1]
    assert abs(_corr(u[0, :, 0], u[0, :, 1])) < 5 / math.sqrt(m)
    assert abs(_corr(u[0, :, 0], u[1, :, 0])) < 5 / math.sqrt(m)
    assert abs(_corr(u[0, :-1, 0], u[0, 1:, 0])) < 5 / math.sqrt(m - 1)
    # uniform and normal streams at the same (key, step, index) are independent
    z = _normals(KEY, 3, 1, 0, m)[0]
    assert abs(_corr(u[0, :, 0], z[:, 0])) < 5 / math.sqrt(m)
    assert abs(_corr(u[0, :, 0], z[:, 0] ** 2)) < 5 / math.sqrt(m)


def test_uniform_never_zero_even_for_extreme_words():
    from rheosim.core.rng import _unit

    lo = _unit(np.uint64(0))
    hi = _unit(np.uint64(2**64 - 1))
    assert lo == 2.0**-53 and lo > 0.0
    assert hi == 1.0 - 2.0**-53 and hi < 1.0


# --- seed_key -----------------------------------------------------------------------------

def test_seed_key():
    k = seed_key(0)
    assert isinstance(k, np.uint64)
    assert int(k) == 0xE220A8397B1DCDAF  # SplitMix64's first output from state 0
    seeds = [0, 1, 2, 42, 2**31, 2**63 - 1]
    keys = [seed_key(s) for s in seeds]
    assert len(set(int(k) for k in keys)) == len(seeds)
    for s, k in zip(seeds, keys):
        assert int(_seed_key_jit(s)) == int(k)
    assert int(_seed_key_jit(np.uint64(2**64 - 1))) == int(seed_key(2**64 - 1))
    with pytest.raises(ValueError):
        seed_key(-1)
    with pytest.raises(ValueError):
        seed_key(2**64)


def test_batch_normals_are_the_scalar_stream():
    """normal_pairs (vectorized, in blocks of 1024) gives exactly normal_pair row by row,
    across block edges and from any starting index; the Brownian batch kernel likewise."""
    from rheosim.plugins.noise.brownian import brownian_kick, brownian_kicks
    from rheosim.core.rng import normal_pairs

    key = seed_key(17)
    for step, index0, n in [(0, 0, 1), (5, 0, 2500), (123456789, 77, 1030)]:
        out = np.empty((n, 2))
        normal_pairs(key, step, index0, out)
        ref = np.array([normal_pair(key, step, index0 + k) for k in range(n)])
        assert np.array_equal(out, ref)
    sz = np.linspace(0.5, 2.0, 1500)
    kicks = np.empty((sz.size, 2))
    brownian_kicks(key, 9, 0.3, sz, kicks)
    ref = np.array([brownian_kick(key, 9, i, 0.3 * sz[i]) for i in range(sz.size)])
    assert np.array_equal(kicks, ref)


def test_scaled_batch_normals_are_the_scaled_scalar_stream():
    """scaled_normal_pairs(_at) (one pass, the scale applied as each normal is made) gives exactly
    amp * sz[k] * normal_pair row by row, across block edges, by index and by permanent id; the
    sorted loops' Brownian batch kernel likewise."""
    from rheosim.plugins.noise.brownian import brownian_kick, brownian_kicks_at
    from rheosim.core.rng import scaled_normal_pairs, scaled_normal_pairs_at

    key = seed_key(5)
    rng = np.random.default_rng(3)
    for step, n in [(0, 1), (41, 1024), (987654321, 2100)]:
        sz = rng.uniform(0.3, 3.0, n)
        out = np.empty((n, 2))
        scaled_normal_pairs(key, step, 0.7, sz, out)
        ref = np.array([(0.7 * sz[k]) * np.array(normal_pair(key, step, k)) for k in range(n)])
        assert np.array_equal(out, ref)
        ids = rng.permutation(n).astype(np.int64) + 11
        scaled_normal_pairs_at(key, step, 0.7, sz, ids, out)
        ref = np.array([(0.7 * sz[k]) * np.array(normal_pair(key, step, ids[k])) for k in range(n)])
        assert np.array_equal(out, ref)
        brownian_kicks_at(key, step, 0.7, sz, ids, out)
        ref = np.array([brownian_kick(key, step, ids[k], 0.7 * sz[k]) for k in range(n)])
        assert np.array_equal(out, ref)
