"""A sparse LU whose solves with many right-hand sides stay linear in their number.

SuperLU (scipy.sparse.linalg.splu) solves a block of k right-hand sides in one call at a cost far above k single
solves once k is large: on the allocation's sensitivity system (ConicModel.curvature: one column per piece) of a
241-piece corridor, 7.0 s for the 241 columns at once against 0.24 s in blocks of 16 (0.77 s one at a time), and
the ratio grows with the pieces. SparseLU.solve hands the columns over in blocks of BLOCK, so a curvature costs
N right-hand sides of O(N) each, not worse (benchmarks/long_trajectories.py measures it against the single
call)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_module

sp = lazy_module("scipy.sparse")  # imported when first used (a `plan` imports this module, never runs it)

BLOCK = 16  # right-hand sides per SuperLU call: 4 / 8 / 16 / 32 / all took 357 / 322 / 235 / 711 / 6954 ms (241 pieces)


@dataclass(frozen=True, eq=False)
class SparseLU:
    """SuperLU's factors of a square sparse matrix K; solve() takes the right-hand sides in blocks of BLOCK."""

    lu: object  # scipy.sparse.linalg.SuperLU
    block: int = BLOCK

    def solve(self, B: np.ndarray) -> np.ndarray:
        """X with K X = B, for B of shape (n,) or (n, k)."""
        B = np.asarray(B, float)
        if B.ndim == 1 or B.shape[1] <= self.block:
            return self.lu.solve(B)
        return np.hstack([self.lu.solve(np.ascontiguousarray(B[:, j: j + self.block]))
                          for j in range(0, B.shape[1], self.block)])


def sparse_lu(K: sp.spmatrix, block: int = BLOCK) -> SparseLU:
    """The LU of a square sparse matrix K (SuperLU, its default column order); raises RuntimeError when K is
    singular, as splu does."""
    from scipy.sparse.linalg import splu

    return SparseLU(splu(sp.csc_matrix(K)), int(block))
