"""A seeded random number generator for blocks: xoshiro256** (Blackman & Vigna, 2018).

Blocks keep the generator's four 64-bit words in their own state array, so every random block
is deterministic from its seed and independent of every other (numba's np.random has one global
stream per thread, which would couple blocks and depend on execution order).

    state = seed_state(seed)            # at load time: 4 words from splitmix64(seed)
    states = seed_states(seed, n)       # n generators (one per element), n × 4 words
    x = next_uniform(state)             # in a numba function: a double in [0, 1)
    z = next_normal(state)              # a standard normal (Box–Muller)

The words are stored as int64 (the pools' integer type) and reinterpreted as uint64.
"""
import math

import numpy as np
from numba import uint64

from pipeline.block import compiled_helper

_MASK = (1 << 64) - 1


def splitmix64(seed: int, n: int) -> list[int]:
    """The first n outputs of splitmix64 started at `seed` (Vigna's recommended seeder)."""
    x = seed & _MASK
    words = []
    for _ in range(n):
        x = (x + 0x9E3779B97F4A7C15) & _MASK
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        words.append(z ^ (z >> 31))
    return words


def seed_state(seed: int) -> np.ndarray:
    """Four state words from splitmix64(seed), as int64 (never all zero)."""
    return seed_states(seed, 1)[0]


def seed_states(seed: int, n: int) -> np.ndarray:
    """n generators (n × 4 words) from one seed: generator j takes splitmix64 outputs 4j … 4j+3.

    Generator 0 is seed_state(seed), so a vector block's first element draws the same numbers
    as a scalar block with the same seed; the others start from unrelated states.
    """
    words = np.array(splitmix64(seed, 4 * n), dtype=np.uint64).reshape(n, 4)
    return words.view(np.int64).copy()


@compiled_helper
def _rotl(x, k):
    return (x << uint64(k)) | (x >> uint64(64 - k))


@compiled_helper
def next_u64(state):
    """The next 64-bit output of xoshiro256** (state: 4 int64 words, updated in place)."""
    s0, s1, s2, s3 = uint64(state[0]), uint64(state[1]), uint64(state[2]), uint64(state[3])
    result = _rotl(s1 * uint64(5), 7) * uint64(9)
    t = s1 << uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3   # same bits, stored as int64
    return result


@compiled_helper
def next_uniform(state):
    """A double in [0, 1): the top 53 bits of the next output, times 2⁻⁵³."""
    return float(next_u64(state) >> uint64(11)) * (1.0 / 9007199254740992.0)


@compiled_helper
def next_normal(state):
    """A standard normal deviate, Box–Muller: sqrt(−2 ln u1) · cos(2π u2), u1 in (0, 1]."""
    u1 = 1.0 - next_uniform(state)
    u2 = next_uniform(state)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
