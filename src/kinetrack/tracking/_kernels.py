"""Compiled per-track loops of the batched Kalman filter.

Profile (1000 tracks, n = 4, m = 2, numpy 2.4): the vectorised numpy update took 450-590 us
per step, about 15 array operations of 20-40 us each, almost all of it per-call overhead of
numpy's batched products of 2x2 and 4x4 matrices; filterpy takes 19 us per track and step.
These loops do the same arithmetic with the tracks as the innermost, contiguous loop, so it
vectorises: 50 us (predict) + 155 us (update) per step of 1000 tracks on the same machine
(DESIGN.md: numba for hot loops that numpy cannot express, ``cache=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["predict_batch", "update_batch"]

_LOG_2PI = math.log(2.0 * math.pi)
# IEEE-safe fast-math: reassociation and contraction let loops vectorise; NaN and inf keep
# their meaning (missing measurements are NaN)
_FAST = {"reassoc", "contract", "arcp", "nsz"}


@numba.njit(cache=True, fastmath=_FAST)
def predict_batch(x, P, F, Q, x_out, P_out):  # pragma: no cover - compiled
    """``x- = F x``, ``P- = F P F^T + Q`` (lower triangle mirrored) for x (B, n), P (B, n, n).

    Tracks innermost, zero entries of F skipped (kinematic models are sparse).
    """
    B, n = x.shape
    Pt = np.empty((n, n, B))
    for i in range(n):
        for j in range(n):
            for b in range(B):
                Pt[i, j, b] = P[b, i, j]
    FP = np.zeros((n, n, B))
    for i in range(n):
        for k in range(n):
            f = F[i, k]
            if f != 0.0:
                for j in range(n):
                    for b in range(B):
                        FP[i, j, b] += f * Pt[k, j, b]
    out = np.empty((n, n, B))
    for i in range(n):
        for j in range(i + 1):
            for b in range(B):
                out[i, j, b] = Q[i, j]
            for k in range(n):
                f = F[j, k]
                if f != 0.0:
                    for b in range(B):
                        out[i, j, b] += FP[i, k, b] * f
    for b in range(B):
        for i in range(n):
            s = 0.0
            for k in range(n):
                s += F[i, k] * x[b, k]
            x_out[b, i] = s
            for j in range(i + 1):
                P_out[b, i, j] = out[i, j, b]
                P_out[b, j, i] = out[i, j, b]


# long: one compiled loop over the batch's filters (numba), the Kalman update of each written out in scalars: split into calls it would be slower per step than filterpy
@numba.njit(cache=True, fastmath=_FAST)
def update_batch(x, P, z, H, R, x_out, P_out, nu_out, S_out, ll_out):  # pragma: no cover - compiled
    """Joseph-form update of every track; returns the index of the first track whose
    innovation covariance is not positive definite, or -1. All-NaN rows of z are missing.

    Tracks are the innermost loop (arrays laid out (.., .., B)), so every step is a
    contiguous, independent loop that the compiler vectorises.
    """
    B, n = x.shape
    m = H.shape[0]
    Pt = np.empty((n, n, B))
    for i in range(n):
        for j in range(n):
            for b in range(B):
                Pt[i, j, b] = P[b, i, j]
    PHt = np.zeros((n, m, B))
    for i in range(n):
        for j in range(m):
            for k in range(n):
                h = H[j, k]
                if h != 0.0:
                    for b in range(B):
                        PHt[i, j, b] += Pt[i, k, b] * h
    S = np.empty((m, m, B))
    for i in range(m):
        for j in range(i + 1):
            for b in range(B):
                S[i, j, b] = R[i, j]
            for k in range(n):
                h = H[i, k]
                if h != 0.0:
                    for b in range(B):
                        S[i, j, b] += h * PHt[k, j, b]
            for b in range(B):
                S[j, i, b] = S[i, j, b]
    # Cholesky S = L L^T, L^-1, S^-1 = L^-T L^-1, log det S = 2 sum log L_ii
    L = np.zeros((m, m, B))
    for i in range(m):
        for j in range(i + 1):
            for b in range(B):
                s = S[i, j, b]
                for k in range(j):
                    s -= L[i, k, b] * L[j, k, b]
                if i == j:
                    L[i, i, b] = math.sqrt(s) if s > 0.0 else np.nan
                else:
                    L[i, j, b] = s / L[j, j, b]
    for b in range(B):
        for i in range(m):
            if not L[i, i, b] > 0.0:
                return b
    Linv = np.zeros((m, m, B))
    logdet = np.zeros(B)
    for i in range(m):
        for b in range(B):
            logdet[b] += 2.0 * math.log(L[i, i, b])
            Linv[i, i, b] = 1.0 / L[i, i, b]
        for j in range(i):
            for b in range(B):
                s = 0.0
                for k in range(j, i):
                    s -= L[i, k, b] * Linv[k, j, b]
                Linv[i, j, b] = s / L[i, i, b]
    Sinv = np.zeros((m, m, B))
    for i in range(m):
        for j in range(m):
            for k in range(max(i, j), m):
                for b in range(B):
                    Sinv[i, j, b] += Linv[k, i, b] * Linv[k, j, b]
    nu = np.empty((m, B))
    for j in range(m):
        for b in range(B):
            s = z[b, j]
            for k in range(n):
                s -= H[j, k] * x[b, k]
            nu[j, b] = s
    K = np.zeros((n, m, B))
    for i in range(n):
        for j in range(m):
            for k in range(m):
                for b in range(B):
                    K[i, j, b] += PHt[i, k, b] * Sinv[k, j, b]
    A = np.zeros((n, n, B))  # I - K H
    for i in range(n):
        for j in range(n):
            for b in range(B):
                A[i, j, b] = 1.0 if i == j else 0.0
            for k in range(m):
                h = H[k, j]
                if h != 0.0:
                    for b in range(B):
                        A[i, j, b] -= K[i, k, b] * h
    AP = np.zeros((n, n, B))
    for i in range(n):
        for j in range(n):
            for k in range(n):
                for b in range(B):
                    AP[i, j, b] += A[i, k, b] * Pt[k, j, b]
    KR = np.zeros((n, m, B))
    for i in range(n):
        for j in range(m):
            for k in range(m):
                r = R[k, j]
                for b in range(B):
                    KR[i, j, b] += K[i, k, b] * r
    Pn = np.zeros((n, n, B))  # Joseph form A P A^T + K R K^T, lower triangle mirrored
    for i in range(n):
        for j in range(i + 1):
            for k in range(n):
                for b in range(B):
                    Pn[i, j, b] += AP[i, k, b] * A[j, k, b]
            for k in range(m):
                for b in range(B):
                    Pn[i, j, b] += KR[i, k, b] * K[j, k, b]
    for b in range(B):
        missing = True
        for j in range(m):
            if not math.isnan(z[b, j]):
                missing = False
        for i in range(m):
            for j in range(m):
                S_out[b, i, j] = S[i, j, b]
        if missing:
            for i in range(n):
                x_out[b, i] = x[b, i]
                for j in range(n):
                    P_out[b, i, j] = P[b, i, j]
            for j in range(m):
                nu_out[b, j] = np.nan
            ll_out[b] = 0.0
            continue
        for i in range(n):
            s = x[b, i]
            for j in range(m):
                s += K[i, j, b] * nu[j, b]
            x_out[b, i] = s
            for j in range(i + 1):
                P_out[b, i, j] = Pn[i, j, b]
                P_out[b, j, i] = Pn[i, j, b]
        d2 = 0.0
        for i in range(m):
            nu_out[b, i] = nu[i, b]
            for j in range(m):
                d2 += nu[i, b] * Sinv[i, j, b] * nu[j, b]
        ll_out[b] = -0.5 * (d2 + logdet[b] + m * _LOG_2PI)
    return -1
