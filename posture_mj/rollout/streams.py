"""Per-path random streams.

Every random number a rollout uses comes from a generator seeded by ``(seed, path, stream)``
alone, so a path's noise (and therefore its trajectory) is the same whatever the number of
paths, the thread count or the chunking of a study.  Separate streams for the platform and the
controller let a study switch controller noise off while keeping the same platform path (the
indirect identification approach needs exactly that).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import PostureError

#: Stream of the prescribed base (platform) acceleration noise.
PLATFORM = 0
#: Stream of the controller (torque) noise.
CONTROLLER = 1
#: Stream for random initial states.
INITIAL = 2
#: Stream of the random initial guesses of the indirect approach
#: (:func:`posture_mj.identification.indirect.perturbed_gains`; PCG64, not SFC64, kept so
#: that published initial guesses stay the same).
PERTURBED_GAINS = 3
#: Stream of the random spectrum (phases) of a band-limited platform displacement.
PLATFORM_SPECTRUM = 4
#: Stream of the white measurement noise of
#: :func:`posture_mj.identification.add_measurement_noise`.
MEASUREMENT_NOISE = 20
#: Stream of ``manifold_pd``'s constant joint-torque disturbance (seeded by the controller's
#: own ``disturbance_seed``, not the rollout seed).
DISTURBANCE = 10


def check_seed(seed: object) -> int:
    """Validate a seed: a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise PostureError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def path_generator(seed: int, path: int, stream: int) -> np.random.Generator:
    """The generator of one path's stream.

    The bit generator is SFC64 (a small chaotic counter generator that passes the standard
    statistical batteries): normal variates from it cost about a third of PCG64's here, and a
    Monte-Carlo rollout draws three per path and physics step.
    """
    return np.random.Generator(np.random.SFC64(np.random.SeedSequence([seed, path, stream])))


# numpy's SeedSequence and SFC64 seeding (numpy/random/bit_generator.pyx, _sfc64.pyx,
# src/sfc64/sfc64.h), vectorised over paths for :func:`sfc64_words`
_POOL = 4
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_U32 = np.uint32


def _words32(value: int) -> list[int]:
    """An int as SeedSequence's entropy words (32-bit, least significant first; 0 is [0])."""
    out = [value & 0xFFFFFFFF]
    value >>= 32
    while value:
        out.append(value & 0xFFFFFFFF)
        value >>= 32
    return out


def _pool(entropy: np.ndarray) -> np.ndarray:
    """SeedSequence.mix_entropy of ``(n, L)`` uint32 entropy words: ``(n, 4)`` pools."""
    n, length = entropy.shape
    with np.errstate(over="ignore"):
        hash_const = _U32(_INIT_A)

        def hashmix(value: np.ndarray) -> np.ndarray:
            nonlocal hash_const
            value = value ^ hash_const
            hash_const = _U32(hash_const * _U32(_MULT_A))
            value = value * hash_const
            return value ^ (value >> _U32(16))

        def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            r = _U32(_MIX_L) * x - _U32(_MIX_R) * y
            return r ^ (r >> _U32(16))

        pool = np.empty((n, _POOL), dtype=_U32)
        for i in range(_POOL):
            pool[:, i] = hashmix(entropy[:, i] if i < length else np.zeros(n, _U32))
        for i_src in range(_POOL):
            for i_dst in range(_POOL):
                if i_src != i_dst:
                    pool[:, i_dst] = mix(pool[:, i_dst], hashmix(pool[:, i_src]))
        for i_src in range(_POOL, length):
            for i_dst in range(_POOL):
                pool[:, i_dst] = mix(pool[:, i_dst], hashmix(entropy[:, i_src]))
    return pool


def _generate_state64(pool: np.ndarray, n_words: int) -> np.ndarray:
    """SeedSequence.generate_state(n_words, uint64) of ``(n, 4)`` pools."""
    n = len(pool)
    out = np.empty((n, 2 * n_words), dtype=_U32)
    with np.errstate(over="ignore"):
        hash_const = _U32(_INIT_B)
        for i in range(2 * n_words):
            v = pool[:, i % _POOL] ^ hash_const
            hash_const = _U32(hash_const * _U32(_MULT_B))
            v = v * hash_const
            out[:, i] = v ^ (v >> _U32(16))
    return out.astype("<u4").view("<u8").astype(np.uint64)


def _sfc64_seeded(seed3: np.ndarray) -> np.ndarray:
    """SFC64's state after ``sfc64_set_seed``: ``(seed0, seed1, seed2, counter 1)`` and 12
    outputs discarded."""
    s = np.concatenate([seed3, np.ones((len(seed3), 1), np.uint64)], axis=1)
    a, b, c, d = (s[:, i].copy() for i in range(4))
    with np.errstate(over="ignore"):
        for _ in range(12):
            tmp = a + b + d
            d = d + np.uint64(1)
            a = b ^ (b >> np.uint64(11))
            b = c + (c << np.uint64(3))
            c = ((c << np.uint64(24)) | (c >> np.uint64(40))) + tmp
    return np.stack([a, b, c, d], axis=1)


def sfc64_words(seed: int, paths: Sequence[int], stream: int) -> np.ndarray:
    """``(n_paths, 4)`` uint64: the state words of :func:`path_generator` ``(seed, path,
    stream)`` before any draw, for all paths at once (numpy's SeedSequence and SFC64 seeding,
    vectorised: about 0.5 us a path instead of 14 us for the generator;
    ``tests/test_streams.py`` checks them against numpy's)."""
    seed, stream = check_seed(seed), int(stream)
    paths = np.asarray(paths, dtype=np.int64).reshape(-1)
    out = np.empty((len(paths), 4), dtype=np.uint64)
    head, tail = _words32(seed), _words32(stream)
    big = paths >= 2 ** 32  # a path id of two entropy words: one by one (not in practice)
    small = np.nonzero(~big)[0]
    if len(small):
        entropy = np.empty((len(small), len(head) + 1 + len(tail)), dtype=_U32)
        entropy[:, :len(head)] = head
        entropy[:, len(head)] = paths[small]
        entropy[:, len(head) + 1:] = tail
        out[small] = _sfc64_seeded(_generate_state64(_pool(entropy), 3))
    for i in np.nonzero(big)[0]:
        entropy = np.array([head + _words32(int(paths[i])) + tail], dtype=_U32)
        out[i] = _sfc64_seeded(_generate_state64(_pool(entropy), 3))[0]
    return out


class PathStreams:
    """One generator per path for one stream; draws are consumed step by step.

    Drawing ``(n_steps, k)`` numbers at once yields the same numbers as drawing them step by
    step, so blocks of any length give identical noise.  The generators are made at the first
    draw: a lane whose native plugin draws the stream itself only reads :meth:`words`.
    """

    def __init__(self, seed: int, paths: Sequence[int], stream: int) -> None:
        self.seed = check_seed(seed)
        self.paths = np.asarray(paths, dtype=int)
        self.stream = stream
        self._gens: list[np.random.Generator] | None = None

    @property
    def n_paths(self) -> int:
        return len(self.paths)

    def _generators(self) -> list[np.random.Generator]:
        if self._gens is None:
            self._gens = [path_generator(self.seed, int(p), self.stream) for p in self.paths]
        return self._gens

    def words(self) -> np.ndarray:
        """``(n_paths, 4)`` uint64: each path's SFC64 state words (what the native plugin
        draws its in-step noise from, continuing each stream)."""
        if self._gens is None:  # nothing drawn yet
            return sfc64_words(self.seed, self.paths, self.stream)
        return np.array([g.bit_generator.state["state"]["state"] for g in self._gens],
                        dtype=np.uint64).reshape(self.n_paths, 4)

    def standard_normal(self, n_steps: int, k: int) -> np.ndarray:
        """``(n_steps, n_paths, k)`` standard normal numbers, each path from its own stream.

        Each path's numbers are drawn straight into its own contiguous block (no temporary,
        less than half the cost of copying them into a step-major array); the result is a
        step-major view of that path-major buffer.
        """
        buf = np.empty((self.n_paths, n_steps, k))
        for i, gen in enumerate(self._generators()):
            gen.standard_normal((n_steps, k), out=buf[i])
        return buf.transpose(1, 0, 2)
