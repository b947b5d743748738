"""Merwe scaled sigma points: weights and points (van der Merwe 2004).

lambda = alpha^2 (n + kappa) - n, gamma = sqrt(n + lambda),
Wm0 = lambda / (n + lambda), Wc0 = Wm0 + 1 - alpha^2 + beta,
Wmi = Wci = 1 / (2 (n + lambda)) for i = 1..2n;
points chi0 = x, chi_i = x + gamma L[:, i-1], chi_{n+i} = x - gamma L[:, i-1],
with L the lower Cholesky factor of P (P = L L^T). This is the order and the
scaling of filterpy's MerweScaledSigmaPoints.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vehicle_state_estimator.settings import UkfScaling
from vehicle_state_estimator.signals import FloatArray


class MerweWeights(NamedTuple):
    """Mean weights Wm (2n+1), covariance weights Wc (2n+1), spread gamma."""

    wm: FloatArray
    wc: FloatArray
    gamma: float


def merwe_weights(n: int, scaling: UkfScaling) -> MerweWeights:
    """Weights of the 2n+1 Merwe scaled sigma points of an n-dimensional state."""
    a, b, k = scaling.alpha, scaling.beta, scaling.kappa
    lam = a * a * (n + k) - n
    c = 0.5 / (n + lam)
    wm = np.full(2 * n + 1, c)
    wc = np.full(2 * n + 1, c)
    wm[0] = lam / (n + lam)
    wc[0] = lam / (n + lam) + (1.0 - a * a + b)
    return MerweWeights(wm, wc, float(np.sqrt(n + lam)))


def sigma_points(x: FloatArray, sqrt_p: FloatArray, gamma: float) -> FloatArray:
    """The (2n+1, n) sigma points of mean x and lower Cholesky factor sqrt_p."""
    spread = gamma * sqrt_p.T  # row i = gamma * column i of L
    return np.vstack([x[None, :], x[None, :] + spread, x[None, :] - spread])
