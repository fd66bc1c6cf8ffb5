"""Small dense linear algebra for the kernels (systems of at most six unknowns).

Written out instead of calling LAPACK through numba: at this size a call's set-up costs more
than the arithmetic, and no SciPy is needed. Every function works in place on arrays the
caller owns, so a settle iteration allocates nothing.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

__all__ = ["solve_in_place", "symmetric_top_eigen"]


@kernel
def solve_in_place(A, b, n):
    """Solve A[:n, :n] x = b[:n] by Gaussian elimination with partial pivoting; x is left in
    ``b`` (A and b are overwritten). If A is singular (or not finite) returns False with b[:n]
    all NaN, so that no caller goes on with a half-eliminated, finite-looking answer."""
    for c in range(n):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > big:
                big, p = abs(A[r, c]), r
        if big == 0.0 or not np.isfinite(big):
            for k in range(n):
                b[k] = np.nan
            return False
        if p != c:
            for k in range(n):
                A[c, k], A[p, k] = A[p, k], A[c, k]
            b[c], b[p] = b[p], b[c]
        piv = A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] / piv
            if f != 0.0:
                for k in range(c, n):
                    A[r, k] -= f * A[c, k]
                b[r] -= f * b[c]
    for r in range(n - 1, -1, -1):
        s = b[r]
        for k in range(r + 1, n):
            s -= A[r, k] * b[k]
        b[r] = s / A[r, r]
    return True


@kernel
def symmetric_top_eigen(S, n, vec, V):
    """Largest eigenvalue of the symmetric S[:n, :n] (overwritten) and its unit eigenvector in
    ``vec`` (sign arbitrary), by cyclic Jacobi rotations; ``V`` (n, n) is scratch."""
    for i in range(n):
        for j in range(n):
            V[i, j] = 1.0 if i == j else 0.0
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale += S[i, j] * S[i, j]
    for _ in range(60):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += S[i, j] * S[i, j]
        if off <= 1e-30 * scale or off == 0.0:
            break
        for p in range(n):
            for q in range(p + 1, n):
                apq = S[p, q]
                if apq == 0.0:
                    continue
                theta = (S[q, q] - S[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    skp, skq = S[k, p], S[k, q]
                    S[k, p], S[k, q] = c * skp - s * skq, s * skp + c * skq
                for k in range(n):
                    spk, sqk = S[p, k], S[q, k]
                    S[p, k], S[q, k] = c * spk - s * sqk, s * spk + c * sqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p], V[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    top = 0
    for i in range(1, n):
        if S[i, i] > S[top, top]:
            top = i
    for i in range(n):
        vec[i] = V[i, top]
    return S[top, top]
