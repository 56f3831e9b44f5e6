"""Bernstein (Bezier) basis on normalised time s in [0, 1]: evaluation, derivatives, Gram matrices.

A degree-n piece with control points c (n+1,) is q(s) = sum_j c_j B_j^n(s). Its k-th s-derivative is a
degree n-k Bezier whose control points are n!/(n-k)! times the k-th forward differences of c. In real
time t = t0 + s T, d^k/dt^k = T^-k d^k/ds^k, so the cost of a piece is
    int_0^T |p^(r)(t)|^2 dt = T^(1 - 2r) c^T H_r c,   H_r = D_r^T G_{n-r} D_r,
with G_m the Gram matrix of the degree-m Bernstein basis on [0, 1].
"""

from __future__ import annotations

from functools import cache
from math import comb, factorial

import numpy as np


@cache
def difference_matrix(n: int, k: int) -> np.ndarray:
    """D (n+1-k, n+1): control points of the k-th s-derivative of a degree-n Bezier, D @ c."""
    D = np.eye(n + 1)
    for j in range(k):
        m = n - j
        step = np.zeros((m, m + 1))
        idx = np.arange(m)
        step[idx, idx] = -m
        step[idx, idx + 1] = m
        D = step @ D
    D.setflags(write=False)
    return D


@cache
def gram(m: int) -> np.ndarray:
    """G (m+1, m+1): int_0^1 B_i^m(s) B_j^m(s) ds = C(m,i) C(m,j) / ((2m+1) C(2m, i+j))."""
    G = np.array([[comb(m, i) * comb(m, j) / ((2 * m + 1) * comb(2 * m, i + j)) for j in range(m + 1)]
                  for i in range(m + 1)])
    G.setflags(write=False)
    return G


@cache
def cost_matrix(n: int, r: int) -> np.ndarray:
    """H_r (n+1, n+1) on normalised time: int_0^1 (d^r q/ds^r)^2 ds = c^T H_r c."""
    if r > n:
        return np.zeros((n + 1, n + 1))
    D = difference_matrix(n, r)
    H = D.T @ gram(n - r) @ D
    H = (H + H.T) / 2
    H.setflags(write=False)
    return H


@cache
def cost_factor(n: int, r: int) -> np.ndarray:
    """L (n+1-r, n+1) with L^T L = H_r (Cholesky of the Gram matrix times D_r)."""
    R = np.linalg.cholesky(gram(n - r)).T
    L = R @ difference_matrix(n, r)
    L.setflags(write=False)
    return L


def basis(n: int, s: np.ndarray) -> np.ndarray:
    """B (len(s), n+1): the degree-n Bernstein basis at normalised times s."""
    s = np.asarray(s, float).reshape(-1, 1)
    j = np.arange(n + 1)
    binom = np.array([comb(n, int(i)) for i in j], dtype=float)
    with np.errstate(invalid="ignore"):
        B = binom * s**j * (1 - s) ** (n - j)
    return B


def derivative_at_ends(n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Row vectors e0, e1 (n+1,): the k-th s-derivative at s = 0 and s = 1 is e0 @ c and e1 @ c."""
    D = difference_matrix(n, k)
    return D[0].copy(), D[-1].copy()


def falling(n: int, k: int) -> float:
    """n! / (n-k)!."""
    return factorial(n) / factorial(n - k) if k <= n else 0.0


@cache
def subdivision_matrix(m: int, parts: int) -> np.ndarray:
    """S (parts (m+1), m+1): the control points of a degree-m Bezier restricted to each of `parts` equal
    sub-intervals of [0, 1] (de Casteljau), stacked: their convex hulls hold the curve more tightly than the
    original control points (the hull's excess falls as the square of the interval)."""
    def split(P, t):  # de Casteljau at t: (left, right) control points (m+1, k)
        left, right = [P[0]], [P[-1]]
        Q = P
        while len(Q) > 1:
            Q = (1 - t) * Q[:-1] + t * Q[1:]
            left.append(Q[0])
            right.append(Q[-1])
        return np.array(left), np.array(right[::-1])

    out, rest = [], np.eye(m + 1)
    for i in range(parts - 1):
        left, rest = split(rest, 1.0 / (parts - i))
        out.append(left)
    out.append(rest)
    S = np.vstack(out)
    S.setflags(write=False)
    return S
