"""Seeded, counter-based random numbers for the kernel: the same draw for the same
(seed, stream, counter, index), in any order, in any fleet, compiled or not.

A disturbance drawn from a shared generator would depend on which vehicles fly
beside it and in what order; here each draw is a hash of its coordinates, so a
vehicle's wind and sensor noise are a function of its own seed alone, and a
batch gives every run the numbers it gets flown alone.

The hash is Wellons' "lowbias32" integer finaliser (C. Wellons, "Prospecting for
hash functions", 2018), computed in 64-bit integers on 32-bit words so that
numba and plain Python give the same bits (no overflow in either). Normals come
from two 32-bit uniforms by the Box-Muller transform (G. Box, M. Muller, Ann.
Math. Statist. 29(2), 1958); the tails are cut at about 6.7 sigma.
"""

from __future__ import annotations

import math

from ._compile import jit

__all__ = ["hash32", "uniform", "normal"]

_M32 = 0xFFFFFFFF
_GOLDEN = 0x9E3779B9  # the second uniform of a pair: its word xor the golden ratio's bits


@jit
def _mul32(x, c):
    """(x c) mod 2^32 for x, c < 2^32, without a 64-bit overflow: c in two halves."""
    lo = x * (c & 0xFFFF)
    hi = ((x * (c >> 16)) & 0xFFFF) << 16
    return (lo + hi) & _M32


@jit
def hash32(x):
    """A 32-bit word mixed into another (lowbias32); x in [0, 2^32)."""
    x ^= x >> 16
    x = _mul32(x, 0x7FEB352D)
    x ^= x >> 15
    x = _mul32(x, 0x846CA68B)
    x ^= x >> 16
    return x


@jit
def _word(seed, stream, counter, index):
    h = hash32(seed & _M32)
    h = hash32(h ^ (stream & _M32))
    h = hash32(h ^ (counter & _M32))
    return hash32(h ^ (index & _M32))


@jit
def uniform(seed, stream, counter, index):
    """A uniform number in (0, 1) for these four non-negative integers."""
    return (_word(seed, stream, counter, index) + 0.5) * (1.0 / 4294967296.0)


@jit
def normal(seed, stream, counter, index):
    """A standard normal number for these four non-negative integers (Box-Muller)."""
    h = _word(seed, stream, counter, index)
    u1 = (h + 0.5) * (1.0 / 4294967296.0)
    u2 = (hash32(h ^ _GOLDEN) + 0.5) * (1.0 / 4294967296.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
