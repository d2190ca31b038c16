"""Small dense linear algebra that is bit-identical whatever the batch size.

``x @ A.T`` on a ``(n_paths, k)`` array goes through BLAS, whose kernels may round a row
differently depending on where it falls in a block, so a path's result could change with the
number of paths simulated beside it.  The helpers here accumulate in a fixed order with
elementwise operations, so every path's result depends on that path's data only.
"""

from __future__ import annotations

import numpy as np


def apply_matrix(x: np.ndarray, a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``y[..., i] = sum_k a[i, k] x[..., k]`` accumulated in order ``k = 0, 1, ...``.

    Exact zeros of ``a`` are skipped, so sparse maps (identity, selections) cost little.
    """
    a = np.asarray(a, dtype=float)
    x = np.asarray(x, dtype=float)
    rows, cols = a.shape
    if x.shape[-1] != cols:
        raise ValueError(f"matrix of shape {a.shape} cannot act on vectors of size {x.shape[-1]}")
    if out is None:
        out = np.empty(x.shape[:-1] + (rows,))
    tmp = np.empty(x.shape[:-1])
    for i in range(rows):
        yi = out[..., i]
        first = True
        for k in range(cols):
            c = a[i, k]
            if c == 0.0:
                continue
            if first:
                np.multiply(x[..., k], c, out=yi)
                first = False
            else:
                np.multiply(x[..., k], c, out=tmp)
                yi += tmp
        if first:
            yi[...] = 0.0
    return out
