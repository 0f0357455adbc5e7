"""Counter-based random numbers for reproducible Brownian noise.

Every number is a pure function of ``(key, step, index)``: no generator state,
so the noise a particle receives at a given step is the same whatever the
chunking, thread count or order of evaluation.

Public API (all callable from Python and from jitted code)::

    key = seed_key(seed)                      # uint64 key from a user seed >= 0
    z0, z1 = normal_pair(key, step, index)    # two independent N(0, 1)
    normal_pairs(key, step, index0, out)      # out[k] = normal_pair(key, step, index0 + k)
    normal_pairs_at(key, step, ids, out)      # out[k] = normal_pair(key, step, ids[k])
    scaled_normal_pairs(key, step, amp, sz, out)          # out[k] = amp sz[k] normal_pair(key, step, k)
    scaled_normal_pairs_at(key, step, amp, sz, ids, out)  # the same keyed by ids[k]
    u0, u1 = uniform_pair(key, step, index)   # two independent U(0, 1), never 0 or 1
    e = pair_exponential(key, step, a, b)     # Exp(1) of the disk pair (a, b), symmetric (ids < 2**32)
    w0, w1 = threefry2x64(c0, c1, k0, k1)     # the raw 128-bit block (uint64, uint64)

``step`` and ``index`` are any integers; they are reinterpreted as uint64
(two's complement), so negative values are allowed but alias ``2**64 + v``.
Keys should be ``np.uint64`` (as ``seed_key`` returns).  Equal arguments give
equal numbers by design: a second, independent noise source (e.g. rotational
noise next to translational) needs its own key, e.g. ``seed_key(seed + 1)``,
not the same ``(key, step, index)`` again.

Construction
------------
*Bits*: Threefry-2x64 with 13 rounds (Salmon, Moraes, Dror & Shaw, SC'11,
"Parallel random numbers: as easy as 1, 2, 3"; bit-exact with Random123's
``threefry2x64_13``, checked against its known-answer vectors in the tests).
The counter is ``(step, index)``, the key is ``(key, domain)``.  Threefry is
a keyed bijection of the 128-bit counter built from add/rotate/xor only, so
it is cheap in scalar code (no 64x64->128 multiply, unlike Philox).  13 rounds
is the smallest round count Salmon et al. list as Crush-resistant for
Threefry-2x64 (no failures in TestU01 SmallCrush, Crush and BigCrush, run
over many counter/key patterns); Random123 defaults to 20 as a safety
margin, which here costs ~60 % more time per uniform pair.  For simulation
noise (no adversary) 13 rounds of a BigCrush-clean keyed bijection is ample.
The ``domain`` key word separates the uses (normal pairs, uniform pairs and
the ziggurat's rare extra draws), so e.g. ``normal_pair`` and
``uniform_pair`` at the same ``(key, step, index)`` are independent.

*Uniforms*: the top 52 bits ``m`` of a word give ``(m + 0.5) * 2**-52``,
exactly representable, in ``[2**-53, 1 - 2**-53]``: never 0, never 1.

*Normals*: ziggurat with 256 layers (Marsaglia & Tsang 2000, in the
corrected form of Doornik 2005: the layer index (bits 0-7) and the signed
uniform (bits 11-63) come from disjoint bits of one 64-bit word, so they are
independent).  It is an exact rejection method: ~98.5 % of draws return
after one table lookup, one multiply and one compare; the rest (wedges and the
tail beyond r = 3.654) use exp/log and extra words from the same counter with
a retry-numbered domain key, so the output stays a pure function of
``(key, step, index)``.  Cost: ~9 ns per normal pair, ~6.5 ns per uniform pair
(jitted loop, one core of the 2.6 GHz Xeon dev box); Box-Muller with libm
log/sin/cos took ~38 ns per pair there.
"""

from __future__ import annotations

import math
import operator

import numpy as np
from numba import njit, types
from numba.extending import overload

__all__ = ["normal_pair", "normal_pairs", "normal_pairs_at", "scaled_normal_pairs", "scaled_normal_pairs_at", "uniform_pair", "pair_exponential", "seed_key", "threefry2x64"]

_U64 = np.uint64

# --------------------------------------------------------------------------
# Threefry-2x64-13 (Random123 constants)
# --------------------------------------------------------------------------
_R0 = _U64(16)
_R1 = _U64(42)
_R2 = _U64(12)
_R3 = _U64(31)
_R4 = _U64(16)
_R5 = _U64(32)
_R6 = _U64(24)
_R7 = _U64(21)
_SKEIN_PARITY = _U64(0x1BD11BDAA9FC1A22)
_B64 = _U64(64)
_ONE = _U64(1)
_TWO = _U64(2)
_THREE = _U64(3)


@njit(inline="always", cache=True)
def _rotl(x, r):
    return (x << r) | (x >> (_B64 - r))


@njit(inline="always", cache=True)
def _tf2x64_13(c0, c1, k0, k1):
    """Threefry-2x64, 13 rounds.  All arguments must already be uint64."""
    k2 = k0 ^ k1 ^ _SKEIN_PARITY
    x0 = c0 + k0
    x1 = c1 + k1
    # rounds 0-3
    x0 += x1; x1 = _rotl(x1, _R0); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R1); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R2); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R3); x1 ^= x0  # noqa: E702
    x0 += k1
    x1 += k2 + _ONE
    # rounds 4-7
    x0 += x1; x1 = _rotl(x1, _R4); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R5); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R6); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R7); x1 ^= x0  # noqa: E702
    x0 += k2
    x1 += k0 + _TWO
    # rounds 8-11
    x0 += x1; x1 = _rotl(x1, _R0); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R1); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R2); x1 ^= x0  # noqa: E702
    x0 += x1; x1 = _rotl(x1, _R3); x1 ^= x0  # noqa: E702
    x0 += k0
    x1 += k1 + _THREE
    # round 12 (no key injection after an incomplete group of four)
    x0 += x1; x1 = _rotl(x1, _R4); x1 ^= x0  # noqa: E702
    return x0, x1


@njit(cache=True)
def threefry2x64(c0, c1, k0, k1):
    """Raw Threefry-2x64-13 block: counter ``(c0, c1)``, key ``(k0, k1)`` -> two uint64.

    Bit-exact with Random123 ``threefry2x64_13``.  Inputs are cast to uint64.
    """
    return _tf2x64_13(_U64(c0), _U64(c1), _U64(k0), _U64(k1))


# Domain separation: the second key word is (domain << 32) + retry counter.
_DOM_NORMAL = _U64(1 << 32)
_DOM_UNIFORM = _U64(2 << 32)
_DOM_RETRY0 = _U64(3 << 32)  # extra words for the first normal of a pair
_DOM_RETRY1 = _U64(4 << 32)  # extra words for the second normal of a pair
_DOM_PAIR = _U64(5 << 32)  # the exponentials of a pair of disks (pair_exponential)

_SH12 = _U64(12)
_SH11 = np.int64(11)
_MASK8 = _U64(0xFF)
_TWO_M52 = 2.0 ** -52


@njit(inline="always", cache=True)
def _unit(w):
    """Top 52 bits of ``w`` -> (m + 0.5) 2^-52, strictly inside (0, 1)."""
    return (float(np.int64(w >> _SH12)) + 0.5) * _TWO_M52


@njit(inline="always", cache=True)
def _signed_unit(w):
    """Bits 11..63 of ``w`` as a signed uniform (k + 0.5) 2^-52 in (-1, 1), symmetric, never 0."""
    return (float(np.int64(w) >> _SH11) + 0.5) * _TWO_M52


# --------------------------------------------------------------------------
# Ziggurat tables (256 layers), f(x) = exp(-x^2 / 2)
# --------------------------------------------------------------------------
_ZIG_N = 256
_ZIG_R = 3.6541528853610087963519472518  # right edge of the base layer (as numpy / Marsaglia)


def _ziggurat_tables(n: int, r: float):
    f = lambda x: math.exp(-0.5 * x * x)  # noqa: E731
    # area of each layer: base rectangle [0, r] x [0, f(r)] plus the tail
    v = r * f(r) + math.sqrt(0.5 * math.pi) * math.erfc(r / math.sqrt(2.0))
    x = np.empty(n + 1)
    x[0] = v / f(r)  # virtual width of the base layer
    x[1] = r
    for i in range(2, n):
        x[i] = math.sqrt(-2.0 * math.log(v / x[i - 1] + f(x[i - 1])))
    x[n] = 0.0
    closure = x[n - 1] * (1.0 - f(x[n - 1])) / v - 1.0  # top-layer area error
    ratio = x[1:] / x[:-1]  # accept-without-test threshold for layer i
    fx = np.array([f(t) for t in x])
    return x, ratio, fx, closure


_ZX, _ZRATIO, _ZF, _ZIG_CLOSURE = _ziggurat_tables(_ZIG_N, _ZIG_R)
assert abs(_ZIG_CLOSURE) < 1e-9, _ZIG_CLOSURE


@njit(cache=True)
def _normal_slow(w, c0, c1, k0, dom):
    """Wedge / tail / rejection path of the ziggurat (about 1.5 % of draws).

    ``w`` is the word whose fast-path test failed; extra words come from
    ``threefry(c0, c1, k0, dom + j)``, j = 1, 2, ...
    """
    j = _U64(0)
    while True:
        i = np.int64(w & _MASK8)
        su = _signed_unit(w)
        u = abs(su)
        sgn = 1.0 if su > 0.0 else -1.0
        if u < _ZRATIO[i]:
            return su * _ZX[i]
        if i == 0:
            # tail beyond r (Marsaglia 1964)
            while True:
                j += _ONE
                a, b = _tf2x64_13(c0, c1, k0, dom + j)
                xt = -math.log(_unit(a)) / _ZIG_R
                yt = -math.log(_unit(b))
                if 2.0 * yt > xt * xt:
                    return sgn * (_ZIG_R + xt)
        x = u * _ZX[i]
        j += _ONE
        a, b = _tf2x64_13(c0, c1, k0, dom + j)
        # uniform height in the layer [f(x_i), f(x_{i+1})]; accept below the curve
        if _ZF[i] + _unit(a) * (_ZF[i + 1] - _ZF[i]) < math.exp(-0.5 * x * x):
            return sgn * x
        w = b  # rejected: start over with a fresh word


@njit(inline="always", cache=True)
def _normal_from_word(w, c0, c1, k0, dom):
    """Ziggurat fast path: layer from bits 0..7, signed uniform from bits 11..63."""
    i = np.int64(w & _MASK8)
    u = _signed_unit(w)
    if abs(u) < _ZRATIO[i]:
        return u * _ZX[i]
    return _normal_slow(w, c0, c1, k0, dom)


@njit(cache=True)
def normal_pair(key, step, index):
    """Two independent standard normals for ``(key, step, index)``.

    Pure function: the same arguments always give the same pair.
    """
    c0 = _U64(step)
    c1 = _U64(index)
    k0 = _U64(key)
    w0, w1 = _tf2x64_13(c0, c1, k0, _DOM_NORMAL)
    z0 = _normal_from_word(w0, c0, c1, k0, _DOM_RETRY0)
    z1 = _normal_from_word(w1, c0, c1, k0, _DOM_RETRY1)
    return z0, z1


_BLOCK = 1024  # rows per pass of the batch normals (16 KiB of words: stays in L1)


def _counter(i0, ids, k):
    """Row k's counter: ``ids[k]``, or ``i0 + k`` where ``ids`` is None (chosen when compiled)."""


@overload(_counter, inline="always")
def _counter_impl(i0, ids, k):
    if isinstance(ids, types.NoneType):
        return lambda i0, ids, k: i0 + _U64(k)
    return lambda i0, ids, k: _U64(ids[k])


def _scale(amp, sz, k):
    """Row k's factor: ``amp * sz[k]``, or 1.0 where ``sz`` is None (chosen when compiled)."""


@overload(_scale, inline="always")
def _scale_impl(amp, sz, k):
    if isinstance(sz, types.NoneType):
        return lambda amp, sz, k: 1.0
    return lambda amp, sz, k: amp * sz[k]


@njit(cache=True)
def _batch_normals(key, step, index0, ids, amp, sz, out):
    """The batch normals, every variant in one loop: row k's counter is ``ids[k]``, or ``index0 + k``
    where ``ids`` is None; its pair is scaled by ``amp * sz[k]``, or by 1.0 (exactly itself) where
    ``sz`` is None. (None is a type of its own: each variant compiles its own ``_counter`` and
    ``_scale``, with no test in the loops.)

    Per block of rows, the Threefry words are computed first, in a branch-free loop that the
    compiler vectorizes (64-bit lanes, vector rotates); a second loop turns each word into a normal
    (the ziggurat, whose rare slow path keeps it scalar), scaled as it is written.
    """
    n = out.shape[0]
    c0 = _U64(step)
    k0 = _U64(key)
    i0 = _U64(index0)
    w0s = np.empty(_BLOCK, dtype=np.uint64)
    w1s = np.empty(_BLOCK, dtype=np.uint64)
    for b in range(0, n, _BLOCK):
        m = min(_BLOCK, n - b)
        for k in range(m):
            w0, w1 = _tf2x64_13(c0, _counter(i0, ids, b + k), k0, _DOM_NORMAL)
            w0s[k] = w0
            w1s[k] = w1
        for k in range(m):
            c1 = _counter(i0, ids, b + k)
            z0 = _normal_from_word(w0s[k], c0, c1, k0, _DOM_RETRY0)
            z1 = _normal_from_word(w1s[k], c0, c1, k0, _DOM_RETRY1)
            a = _scale(amp, sz, b + k)
            out[b + k, 0] = a * z0
            out[b + k, 1] = a * z1


@njit(cache=True)
def normal_pairs(key, step, index0, out):
    """``out[k] = normal_pair(key, step, index0 + k)`` for every row k of ``out`` (shape (n, 2)).

    Bit-identical to n calls of :func:`normal_pair`, about twice as fast (see ``_batch_normals``).
    """
    _batch_normals(key, step, index0, None, 1.0, None, out)


@njit(cache=True)
def normal_pairs_at(key, step, ids, out):
    """``out[k] = normal_pair(key, step, ids[k])`` for every row k of ``out`` (shape (n, 2)).

    The noise keyed by a permanent disk id rather than the array index (spatially sorted loops):
    bit-identical to :func:`normal_pairs` when ``ids = arange(n) + index0``, and as fast.
    """
    _batch_normals(key, step, 0, ids, 1.0, None, out)


@njit(cache=True)
def scaled_normal_pairs(key, step, amp, sz, out):
    """``out[k] = (amp * sz[k]) * normal_pair(key, step, k)``, both components, in one pass over ``out``.

    Bit-identical to :func:`normal_pairs` followed by the scaling loop (the same products, in the
    same order), without reading ``out`` back: the Brownian kicks of a step.
    """
    _batch_normals(key, step, 0, None, amp, sz, out)


@njit(cache=True)
def scaled_normal_pairs_at(key, step, amp, sz, ids, out):
    """``out[k] = (amp * sz[k]) * normal_pair(key, step, ids[k])``: :func:`scaled_normal_pairs` keyed by
    permanent ids (spatially sorted loops)."""
    _batch_normals(key, step, 0, ids, amp, sz, out)


@njit(cache=True)
def uniform_pair(key, step, index):
    """Two independent uniforms in (0, 1) (never exactly 0 or 1), 52-bit resolution."""
    w0, w1 = _tf2x64_13(_U64(step), _U64(index), _U64(key), _DOM_UNIFORM)
    return _unit(w0), _unit(w1)


@njit(cache=True)
def pair_exponential(key, step, a, b):
    """An exponential number of mean 1 for the pair of disks with ids ``a`` and ``b`` at ``step``:
    the same for (a, b) and (b, a), independent of every other pair and of the normals and uniforms
    at the same key (its own domain word)."""
    lo, hi = (a, b) if a < b else (b, a)
    w0, w1 = _tf2x64_13(_U64(step), (_U64(lo) << _U64(32)) | _U64(hi), _U64(key), _DOM_PAIR)
    return -math.log(_unit(w0))


_GOLDEN = _U64(0x9E3779B97F4A7C15)
_M1 = _U64(0xBF58476D1CE4E5B9)
_M2 = _U64(0x94D049BB133111EB)
_S30 = _U64(30)
_S27 = _U64(27)
_S31 = _U64(31)


_MASK64 = (1 << 64) - 1


def seed_key(seed) -> np.uint64:
    """Scramble a user seed (integer, 0 <= seed < 2**64) into a 64-bit key.

    SplitMix64 output function of ``seed + golden gamma`` (mod 2**64): a
    bijection, so distinct seeds always give distinct keys, and nearby seeds
    give unrelated keys.  From Python it returns ``np.uint64``; pass keys on
    as ``np.uint64`` (a plain Python int key would make Numba compile an int64
    specialisation first and then overflow on keys >= 2**63).  Also callable
    from jitted code (same value, via ``numba.extending.overload``).
    """
    seed = operator.index(seed)
    if not 0 <= seed <= _MASK64:
        raise ValueError(f"seed must be in [0, 2**64), got {seed}")
    z = (seed + 0x9E3779B97F4A7C15) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return np.uint64(z ^ (z >> 31))


@overload(seed_key, jit_options={"cache": True})
def _seed_key_jit(seed):
    if not isinstance(seed, types.Integer):
        return None

    def impl(seed):
        if seed < 0:
            raise ValueError("seed must be >= 0")
        z = _U64(seed) + _GOLDEN
        z = (z ^ (z >> _S30)) * _M1
        z = (z ^ (z >> _S27)) * _M2
        return z ^ (z >> _S31)

    return impl
