"""Per-path random streams (posture_mj.rollout.streams): the state words the native plugin
starts from are numpy's, computed without making the generators."""

from __future__ import annotations

import numpy as np
import pytest

from posture_mj.rollout import streams


def _numpy_words(seed, paths, stream):
    return np.array([streams.path_generator(seed, int(p), stream).bit_generator.state["state"]
                     ["state"] for p in paths], dtype=np.uint64).reshape(len(paths), 4)


@pytest.mark.parametrize("seed, paths, stream", [
    (1, list(range(300)), streams.CONTROLLER),
    (0, [0, 1, 2**31, 2**32 - 1, 2**32, 2**40 + 5], streams.PLATFORM),  # entropy of 1-2 words
    (2**33 + 7, [3, 9, 2**35], streams.PLATFORM_SPECTRUM),  # a seed of two words
    (12345, [4739, 4743, 5191, 0], streams.MEASUREMENT_NOISE),
])
def test_vectorised_seeding_is_numpys(seed, paths, stream):
    """``sfc64_words`` equals SFC64(SeedSequence([seed, path, stream]))'s state, and so does
    ``PathStreams.words`` before a draw (no generator made) and after one (the generators'
    state: the stream continues)."""
    want = _numpy_words(seed, paths, stream)
    assert np.array_equal(streams.sfc64_words(seed, paths, stream), want)
    ps = streams.PathStreams(seed, paths, stream)
    assert np.array_equal(ps.words(), want) and ps._gens is None
    first = ps.standard_normal(3, 2)
    ref = np.stack([streams.path_generator(seed, int(p), stream).standard_normal((3, 2))
                    for p in paths], axis=1)
    assert np.array_equal(first, ref)
    assert not np.array_equal(ps.words(), want)  # three steps drawn: the state moved on
