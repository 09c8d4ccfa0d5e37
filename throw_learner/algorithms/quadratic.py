"""Quadratic models of a function of d variables, fitted by (weighted, ridge) least
squares: MORE's and dmore's surrogate of the return, gn's landing and reward models."""
from __future__ import annotations

import functools
import math

import numpy as np


def quadratic_size(d: int) -> int:
    """The number of quadratic_features of a point in d dimensions."""
    return (d + 1) * (d + 2) // 2


@functools.lru_cache(maxsize=16)
def _upper(d: int):
    return np.triu_indices(d)


def quadratic_features(z):
    """[z_i z_j (i <= j), z, 1] of each row of z: a full quadratic in d dimensions.
    The products are written a block per i (z_i times z_i..z_d), not gathered column
    by column (at d = 70 the gather took most of MORE's update), into an array laid
    out as numpy's hstack of the gathered columns lays it (in Fortran order when z's
    rows are the closer in memory, as MORE's are): the BLAS calls that use the
    features round according to their layout."""
    n, d = z.shape
    k = d * (d + 1) // 2
    if d > 1 and z.strides[0] < z.strides[1]:
        out = np.empty((n, k + d + 1), order='F')
        zt, rows = z.T, out.T  # rows: one per feature, contiguous
        at = 0
        for i in range(d):
            np.multiply(zt[i], zt[i:], out=rows[at:at + d - i])
            at += d - i
    else:
        out = np.empty((n, k + d + 1))
        at = 0
        for i in range(d):
            np.multiply(z[:, i:i + 1], z[:, i:], out=out[:, at:at + d - i])
            at += d - i
    out[:, k:k + d] = z
    out[:, -1] = 1.0
    return out


def block_size(d: int, blocks: int) -> int:
    """The number of block_features of a point in d dimensions."""
    width = d // blocks
    return blocks * width * (width + 1) // 2 + d + 1


def block_features(z, blocks: int):
    """[z_i z_j (i <= j within each of `blocks` equal, contiguous blocks of z's columns),
    z, 1]: a quadratic with no products across the blocks (one block: quadratic_features)."""
    if blocks == 1:
        return quadratic_features(z)
    n, d = z.shape
    width = d // blocks
    products = width * (width + 1) // 2
    return np.hstack([quadratic_features(z[:, j * width:(j + 1) * width])[:, :products]
                      for j in range(blocks)] + [z, np.ones((n, 1))])


def block_quadratic_of(coef, d: int, blocks: int):
    """(A symmetric, block-diagonal, a, c) from block_features coefficients."""
    if blocks == 1:
        return quadratic_of(coef, d)
    width = d // blocks
    products = width * (width + 1) // 2
    quad = np.zeros((d, d))
    for j in range(blocks):
        part = np.r_[coef[j * products:(j + 1) * products], np.zeros(width + 1)]
        quad[j * width:(j + 1) * width, j * width:(j + 1) * width] = quadratic_of(part, width)[0]
    at = blocks * products
    return quad, coef[at:at + d], coef[at + d]


def fold_rows(factor, rows):
    """The R factor of [factor; rows], factor upper triangular (p x p, zero below its
    diagonal), by LAPACK's triangular-pentagonal QR: O(N p^2) for N rows, not the
    O(p^3) of a QR of the stack. A factor in Fortran order is updated in place."""
    from scipy.linalg.lapack import dtpqrt

    upper, _, _, info = dtpqrt(0, min(32, len(factor)), np.asfortranarray(factor),
                               np.array(rows, dtype=float, order='F'),
                               overwrite_a=1, overwrite_b=1)
    if info != 0:
        raise ValueError(f'the QR update failed (LAPACK dtpqrt info {info})')
    return upper


def fit_quadratic(z, y, ridge, weights=None, gram=None):
    """R(z) ~ z^T A z + a^T z + c by ridge least squares, each sample's squared error
    counted `weights` times (once if None); returns (A symmetric, a, c). gram: what
    quadratic_gram(z, ridge, weights) gave, if it was computed before the returns came."""
    if gram is None:
        gram = quadratic_gram(z, ridge, weights)
    phi, weighted, normal = gram
    if weighted is None:
        return normal.fit(y)
    return quadratic_of(np.linalg.solve(normal, weighted.T @ y), z.shape[1])


# Where the terms outnumber the samples this many times over, the sample-space fit
# takes the samples' Gram matrix from the kernel of quadratic features, in O(n^2 d)
# rather than O(n^2 d^2), and never forms the features (at d = 70 they were most of
# MORE's update); below, the features' own product is cheap.
KERNEL_RATIO = 3


def quadratic_gram(z, ridge, weights=None):
    """What fit_quadratic needs of the samples but not of their returns, so that it can
    be done while they are evaluated: (features, weighted features, the normal equations'
    matrix X^T W X + ridge I), or, where the fit is in sample space (fewer samples than
    terms), (None, None, a FeatureDual or KernelDual)."""
    n, d = z.shape
    p = quadratic_size(d)
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    if n < p and ridge > 0:
        if p >= KERNEL_RATIO * n:
            return None, None, KernelDual(z, ridge, w)
        return None, None, FeatureDual(quadratic_features(z), ridge, w, d)
    phi = quadratic_features(z)
    weighted = phi if weights is None else phi * weights[:, None]
    penalty = ridge * np.eye(p)
    penalty[-1, -1] = 0.0  # the constant is not shrunk
    return phi, weighted, weighted.T @ phi + penalty


# A fit with fewer samples n than terms p is the same problem solved by an n x n
# system in place of its p x p one (at 70 dimensions p = 2556). The unshrunk constant
# is the weighted mean's, the rest the ridge fit of the features X centred on their
# weighted mean (the constant left out):
#   (X^T W X + r I)^-1 X^T W y = X^T (W X X^T + r I)^-1 W y          (FeatureDual)
#                              = X^T W^1/2 (W^1/2 X X^T W^1/2 + r I)^-1 W^1/2 y
# (KernelDual, whose matrix is symmetric positive definite and factored by Cholesky).

class FeatureDual:
    """The sample-space fit from the features themselves."""

    def __init__(self, phi, ridge, w, d):
        self.w, self.total, self.d = w, float(w.sum()), d
        self.centre = (w @ phi[:, :-1]) / self.total
        self.x = phi[:, :-1] - self.centre
        self.matrix = w[:, None] * (self.x @ self.x.T) + ridge * np.eye(len(w))

    def fit(self, y):
        level = float(self.w @ y) / self.total
        coef = self.x.T @ np.linalg.solve(self.matrix, self.w * (y - level))
        return quadratic_of(np.append(coef, level - self.centre @ coef), self.d)


def centred_kernel(z, w):
    """X X^T of the quadratic features X of z (the constant left out) centred on their
    w-weighted mean, from the features' kernel k(a, b) = ((a.b)^2 + sum_i a_i^2 b_i^2) / 2
    + a.b (docs/theory.md 6)."""
    # in place where it can be: each temporary of n^2 costs more than a pass over one
    gram = z @ z.T
    squares = z * z
    rest = squares @ squares.T
    rest *= 0.5
    rest += gram
    np.square(gram, out=gram)
    gram *= 0.5
    gram += rest
    total = float(w.sum())
    mean_row = (gram @ w) / total  # k(a, centre) for each sample a
    gram -= mean_row[:, None]
    gram -= mean_row[None, :]
    gram += float(w @ mean_row) / total
    return gram


class KernelDual:
    """The sample-space fit from the features' kernel: the features are never formed,
    and the coefficients X^T alpha are summed from z itself (the products' are
    Z^T diag(alpha) Z less their centre's)."""

    def __init__(self, z, ridge, w):
        from scipy.linalg import cho_factor, cho_solve

        self.z, self.w, self.root = z, w, np.sqrt(w)
        # what the coefficients need of the samples alone: their weighted centre, linear
        # and products' (done here, while the batch is out, not at the fit)
        self.total = float(w.sum())
        self.z_centre = (w @ z) / self.total
        self.products_centre = ((z.T * w) @ z) / self.total
        try:
            factor = cho_factor(self.matrix(ridge), lower=True, overwrite_a=True,
                                check_finite=False)
            self.solve = functools.partial(cho_solve, factor, check_finite=False)
        except np.linalg.LinAlgError:
            # Positive definite only to within rounding: samples far out in the current
            # coordinates (the kernel grows as |z|^4), or nearly repeated, drown the
            # ridge. Solved in its eigenbasis, each eigenvalue held at least at the ridge
            # (as in exact arithmetic) and at the rounding of the largest, as lstsq cuts
            # off its singular values: the fit of what the samples resolve.
            lam, vecs = np.linalg.eigh(self.matrix(ridge))
            floor = max(ridge, float(lam[-1]) * len(lam) * np.finfo(float).eps)
            inverse = 1.0 / np.maximum(lam, floor)
            self.solve = lambda rhs: vecs @ (inverse * (vecs.T @ rhs))

    def matrix(self, ridge):
        """W^1/2 X X^T W^1/2 + ridge I."""
        matrix = centred_kernel(self.z, self.w)
        matrix *= self.root[:, None]
        matrix *= self.root[None, :]
        matrix.flat[::len(matrix) + 1] += ridge
        return matrix

    def fit(self, y):
        z, z_centre, products_centre = self.z, self.z_centre, self.products_centre
        level = float(self.w @ y) / self.total
        alpha = self.root * self.solve(self.root * (y - level))
        spent = float(alpha.sum())
        products = (z.T * alpha) @ z - products_centre * spent
        lin = z.T @ alpha - z_centre * spent
        # the features hold z_j z_k once for j < k: A's off-diagonal is half its coefficient
        quad = 0.5 * (products + np.diag(np.diag(products)))
        return quad, lin, level - (float(np.sum(products_centre * quad)) + float(z_centre @ lin))


def least_squares(a, y):
    """x minimising |a x - y| (y a vector or one column per output), by the QR of [a | y]:
    a tenth of lstsq's SVD at gn's sizes."""
    y = np.asarray(y, dtype=float)
    column = y.ndim == 1
    factor = np.linalg.qr(np.hstack([a, y[:, None] if column else y]), mode='r')
    coef = solve_factor(factor, a.shape[1])
    return coef[:, 0] if column else coef


def solve_factor(factor, p: int, triangular: bool = False):
    """The least-squares coefficients (p x outputs) from the R factor of [a | y], a with
    p columns; the least-norm ones, as lstsq gives them, if a has too few or degenerate rows.
    triangular: by back substitution, O(p^2), not by LU, O(p^3) (whose rounding the
    smaller models' published runs keep)."""
    upper, rhs = factor[:p, :p], factor[:p, p:]
    diagonal = np.abs(np.diag(upper))
    if len(upper) == p and diagonal.min() > 1e-13 * diagonal.max():
        if triangular:
            return back_substitution(factor, p)
        return np.linalg.solve(upper, rhs)
    return np.linalg.lstsq(upper, rhs, rcond=None)[0]


def back_substitution(factor, p: int):
    """solve_factor's coefficients by back substitution, O(p^2). With one output and a
    residual r != 0, factor = [[U, c], [0, r]] itself solves factor v = r e_p as
    v = [-x; 1] with U x = c: no copy of U out of the factor (at p = 1335, a copy took
    more than the solve)."""
    from scipy.linalg import solve_triangular

    if factor.shape == (p + 1, p + 1) and factor[p, p] != 0:
        unit = np.zeros(p + 1)
        unit[p] = factor[p, p]
        return -solve_triangular(factor, unit, check_finite=False)[:p, None]
    return solve_triangular(factor[:p, :p], factor[:p, p:], check_finite=False)


def quadratic_of(coef, d):
    """(A symmetric, a, c) of z^T A z + a^T z + c from its quadratic_features coefficients."""
    rows, cols = _upper(d)
    upper = np.zeros((d, d))
    upper[rows, cols] = coef[:rows.size]
    return 0.5 * (upper + upper.T), coef[rows.size:rows.size + d], coef[rows.size + d]


def ball_maximum(hessian, gradient, radius: float):
    """The y maximising 1/2 y^T H y + g^T y within |y| <= radius (the trust-region
    subproblem, as Moré and Sorensen solve it): y = (eta I - H)^-1 g with the least
    eta >= max(0, lambda_max(H)) that keeps |y| <= radius, found by Newton's method on
    1/|y(eta)| (concave and increasing in eta, so it converges from below), in H's
    eigenbasis; where g has no part along H's top eigenvector (the hard case) y is
    carried out to the boundary along it."""
    lam, vecs = np.linalg.eigh(hessian)
    g = vecs.T @ gradient
    top = float(lam[-1])
    if top < 0:
        y = g / -lam
        if y @ y <= radius ** 2:
            return vecs @ y
    eta = max(top, 0.0)
    if eta == top:
        eta += 1e-12 * max(1.0, abs(top))
        if np.sum((g / (eta - lam)) ** 2) <= radius ** 2:  # the hard case
            off = lam < top - 1e-10 * max(1.0, abs(top))
            y = np.where(off, g / np.where(off, eta - lam, 1.0), 0.0)
            rest = radius ** 2 - float(y @ y)
            y[-1] += math.copysign(math.sqrt(max(rest, 0.0)), g[-1])
            return vecs @ y
    for _ in range(100):
        gap = eta - lam
        y = g / gap
        norm = math.sqrt(float(y @ y))
        slope = float(np.sum(y ** 2 / gap)) / norm ** 3
        shift = (1.0 / norm - 1.0 / radius) / slope
        eta -= shift
        if abs(shift) <= 1e-15 * eta or abs(norm - radius) <= 1e-14 * radius:
            break
    return vecs @ (g / (eta - lam))
