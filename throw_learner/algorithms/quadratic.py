"""Quadratic models of a function of d variables, fitted by (weighted, ridge) least
squares: MORE's and dmore's surrogate of the return, gn's landing and reward models."""
from __future__ import annotations

import numpy as np


def quadratic_size(d: int) -> int:
    """The number of quadratic_features of a point in d dimensions."""
    return (d + 1) * (d + 2) // 2


def quadratic_features(z):
    """[z_i z_j (i <= j), z, 1] of each row of z: a full quadratic in d dimensions."""
    rows, cols = np.triu_indices(z.shape[1])
    return np.hstack([z[:, rows] * z[:, cols], z, np.ones((len(z), 1))])


def fit_quadratic(z, y, ridge, weights=None):
    """R(z) ~ z^T A z + a^T z + c by ridge least squares, each sample's squared error
    counted `weights` times (once if None); returns (A symmetric, a, c)."""
    phi = quadratic_features(z)
    if len(z) < phi.shape[1] and ridge > 0:
        return quadratic_of(_ridge_in_sample_space(phi, y, ridge, weights), z.shape[1])
    weighted = phi if weights is None else phi * weights[:, None]
    penalty = ridge * np.eye(phi.shape[1])
    penalty[-1, -1] = 0.0  # the constant is not shrunk
    return quadratic_of(np.linalg.solve(weighted.T @ phi + penalty, weighted.T @ y), z.shape[1])


def _ridge_in_sample_space(phi, y, ridge, weights=None):
    """fit_quadratic's coefficients with fewer samples n than terms p, by an n x n solve
    in place of its p x p one (at 70 dimensions p = 2556): the same problem. The
    unshrunk constant is the weighted mean's, the rest the ridge fit of the centred
    features, and (X^T W X + r I)^-1 X^T W y = X^T (W X X^T + r I)^-1 W y."""
    w = np.ones(len(y)) if weights is None else np.asarray(weights, dtype=float)
    total = float(w.sum())
    centre, level = (w @ phi[:, :-1]) / total, float(w @ y) / total
    x = phi[:, :-1] - centre
    alpha = np.linalg.solve(w[:, None] * (x @ x.T) + ridge * np.eye(len(y)), w * (y - level))
    coef = x.T @ alpha
    return np.append(coef, level - centre @ coef)


def quadratic_of(coef, d):
    """(A symmetric, a, c) of z^T A z + a^T z + c from its quadratic_features coefficients."""
    rows, cols = np.triu_indices(d)
    upper = np.zeros((d, d))
    upper[rows, cols] = coef[:rows.size]
    return 0.5 * (upper + upper.T), coef[rows.size:rows.size + d], coef[rows.size + d]
