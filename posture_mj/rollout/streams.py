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


class PathStreams:
    """One generator per path for one stream; draws are consumed step by step.

    Drawing ``(n_steps, k)`` numbers at once yields the same numbers as drawing them step by
    step, so blocks of any length give identical noise.
    """

    def __init__(self, seed: int, paths: Sequence[int], stream: int) -> None:
        self.seed = check_seed(seed)
        self.paths = np.asarray(paths, dtype=int)
        self.stream = stream
        self._gens = [path_generator(self.seed, int(p), stream) for p in self.paths]

    @property
    def n_paths(self) -> int:
        return len(self._gens)

    def words(self) -> np.ndarray:
        """``(n_paths, 4)`` uint64: each path's SFC64 state words (what the native plugin
        draws its in-step noise from, continuing each stream)."""
        return np.array([g.bit_generator.state["state"]["state"] for g in self._gens],
                        dtype=np.uint64).reshape(self.n_paths, 4)

    def standard_normal(self, n_steps: int, k: int) -> np.ndarray:
        """``(n_steps, n_paths, k)`` standard normal numbers, each path from its own stream.

        Each path's numbers are drawn straight into its own contiguous block (no temporary,
        less than half the cost of copying them into a step-major array); the result is a
        step-major view of that path-major buffer.
        """
        buf = np.empty((self.n_paths, n_steps, k))
        for i, gen in enumerate(self._gens):
            gen.standard_normal((n_steps, k), out=buf[i])
        return buf.transpose(1, 0, 2)
