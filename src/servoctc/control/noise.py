r"""A counter-based Gaussian generator, the same numbers in Python and in the C runtime.

The sensor's noise must be reproducible from a seed on every path of the loop (the
Python-stepped loop, the one-call C loop, a sweep's worker), so it is not drawn from a
stateful generator: the ``k``-th standard normal of a seed is a pure function of
``(seed, k)``::

    mix(z)    = splitmix64's finaliser:  z ^= z >> 30; z *= 0xBF58476D1CE4E5B9;
                                         z ^= z >> 27; z *= 0x94D049BB133111EB; z ^= z >> 31
    key       = mix(seed + G)                          G = 0x9E3779B97F4A7C15 (all mod 2^64)
    bits(c)   = mix(key + (c + 1) G)                   the c-th 64-bit word of the stream
    u1        = ((bits(2k) >> 11) + 1) 2^-53            in (0, 1]
    u2        = (bits(2k + 1) >> 11) 2^-53              in [0, 1)
    normal(k) = sqrt(-2 ln u1) cos(2 pi u2)            Box-Muller, the cosine branch only

The integer part is exact in numpy's ``uint64`` (wrapping arithmetic) and in C's
``uint64_t``; the three transcendental steps are taken with the C library's ``log``,
``sqrt`` and ``cos`` on both sides (Python's :mod:`math` calls them; numpy's vectorised
versions may differ in the last bit, so they are not used), in the same order of
operations, so that :func:`normals` and ``sv_normal`` of ``servoctc_sim.c`` give the same
doubles bit for bit (a test compares them).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["GOLDEN", "TWO_PI", "normals", "stream_key", "uniform_bits", "uniforms"]

#: splitmix64's increment, 2^64 / golden ratio
GOLDEN = 0x9E3779B97F4A7C15
#: 2 pi as the double both sides multiply by
TWO_PI = 6.283185307179586
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_2M53 = 2.0**-53


def _mix(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on an array of uint64 (wrapping)."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def stream_key(seed: int) -> int:
    """The 64-bit key of a seed's stream (``mix(seed + G)``)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**64:
        raise ValueError(f"seed={seed!r} is invalid; expected an integer from 0 to 2**64 - 1")
    with np.errstate(over="ignore"):
        z = np.array([(seed + GOLDEN) % 2**64], dtype=np.uint64)
        return int(_mix(z)[0])


def uniform_bits(seed: int, counters: np.ndarray) -> np.ndarray:
    """The 64-bit words ``bits(c)`` of the seed's stream at the counters ``c`` (uint64)."""
    key = np.uint64(stream_key(seed))
    c = np.asarray(counters, dtype=np.uint64)
    with np.errstate(over="ignore"):
        return _mix(key + (c + np.uint64(1)) * np.uint64(GOLDEN))


def normals(seed: int, start: int, count: int) -> np.ndarray:
    """The standard normals ``normal(k)`` for ``k = start .. start + count - 1`` of the
    seed's stream (float64), bit for bit those of the C runtime."""
    if count <= 0:
        return np.zeros(0)
    k = np.arange(start, start + count, dtype=np.uint64)
    b1 = uniform_bits(seed, k * np.uint64(2))
    b2 = uniform_bits(seed, k * np.uint64(2) + np.uint64(1))
    u1 = ((b1 >> np.uint64(11)) + np.uint64(1)).astype(float) * _2M53
    u2 = (b2 >> np.uint64(11)).astype(float) * _2M53
    log, sqrt, cos = math.log, math.sqrt, math.cos
    return np.fromiter(
        (
            sqrt(-2.0 * log(a)) * cos(TWO_PI * b)
            for a, b in zip(u1.tolist(), u2.tolist(), strict=True)
        ),
        dtype=float,
        count=count,
    )


def uniforms(seed: int, count: int) -> np.ndarray:
    """``count`` uniforms in ``[0, 1)`` of the seed's stream: the top 53 bits of its
    words ``bits(0) .. bits(count - 1)``."""
    bits = uniform_bits(seed, np.arange(count, dtype=np.uint64))
    return (bits >> np.uint64(11)).astype(float) * _2M53
