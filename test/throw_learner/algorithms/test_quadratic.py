"""The quadratic models (throw_learner/algorithms/quadratic.py)."""
import numpy as np
import pytest

from throw_learner.algorithms.quadratic import fit_quadratic, quadratic_features


def test_quadratic_fit_recovers_a_quadratic():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(4, 4))
    quad, lin = -(a @ a.T) / 2, rng.normal(size=4)
    z = rng.normal(size=(200, 4))
    y = np.einsum('ni,ij,nj->n', z, quad, z) + z @ lin + 3.0
    q, a, c = fit_quadratic(z, y, ridge=0.0)
    np.testing.assert_allclose(q, quad, atol=1e-9)
    np.testing.assert_allclose(a, lin, atol=1e-9)
    assert c == pytest.approx(3.0)
    assert quadratic_features(z).shape == (200, 4 * 5 // 2 + 4 + 1)


@pytest.mark.parametrize('d, n, weighted', [(10, 25, False), (30, 100, True), (70, 100, True)])
def test_a_fit_with_fewer_samples_than_terms_solves_the_ridge_problem(d, n, weighted):
    """Solved in sample space (n x n), it is the p x p normal equations' solution: the
    gradient of the weighted, ridged squared error vanishes, the constant unshrunk."""
    from throw_learner.algorithms.quadratic import quadratic_size

    rng = np.random.default_rng(d)
    z, y = rng.normal(size=(n, d)), rng.normal(size=n)
    w = rng.uniform(0.1, 2.0, n) if weighted else None
    ridge = 1e-3
    quad, lin, c = fit_quadratic(z, y, ridge, w)
    rows, cols = np.triu_indices(d)
    coef = np.concatenate([np.where(rows == cols, 1.0, 2.0) * quad[rows, cols], lin, [c]])
    phi = quadratic_features(z)
    assert n < quadratic_size(d) == phi.shape[1]
    penalty = np.full(phi.shape[1], ridge)
    penalty[-1] = 0.0
    weights = np.ones(n) if w is None else w
    gradient = phi.T @ (weights * (phi @ coef - y)) + penalty * coef
    assert np.abs(gradient).max() < 1e-10 * max(1.0, np.abs(phi.T @ (weights * y)).max())


def test_least_squares_by_qr_is_lstsqs_fit_and_its_least_norm_one_when_degenerate():
    from throw_learner.algorithms.quadratic import least_squares

    rng = np.random.default_rng(3)
    a, y = rng.normal(size=(90, 20)), rng.normal(size=(90, 2))
    np.testing.assert_allclose(least_squares(a, y), np.linalg.lstsq(a, y, rcond=None)[0],
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(least_squares(a, y[:, 0]), np.linalg.lstsq(a, y[:, 0], rcond=None)[0],
                               rtol=1e-10, atol=1e-12)
    twice = np.hstack([a, a[:, :1]])  # a repeated column: the least-norm fit splits it
    np.testing.assert_allclose(least_squares(twice, y), np.linalg.lstsq(twice, y, rcond=None)[0],
                               rtol=1e-8, atol=1e-10)
    few = a[:12]  # fewer rows than columns
    np.testing.assert_allclose(least_squares(few, y[:12]),
                               np.linalg.lstsq(few, y[:12], rcond=None)[0], rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize('seed', range(6))
def test_ball_maximum_is_the_trust_region_step_and_no_point_of_the_ball_beats_it(seed):
    """Concave, indefinite and convex H, inside and on the ball, and the hard case (g
    with no part along H's top eigenvector): the returned y is feasible, satisfies the
    optimality conditions of Moré and Sorensen ((eta I - H) y = g, eta >= 0, eta I - H
    positive semidefinite, eta (radius - |y|) = 0), and beats 2000 random points of the ball."""
    from throw_learner.algorithms.quadratic import ball_maximum

    rng = np.random.default_rng(seed)
    b = rng.normal(size=(6, 6))
    hessian = [-(b @ b.T) - np.eye(6), b + b.T, b @ b.T][seed % 3]
    g = rng.normal(size=6) * 10
    if seed == 5:  # the hard case
        lam, vecs = np.linalg.eigh(hessian)
        g = g - (vecs[:, -1] @ g) * vecs[:, -1]
    for radius in (1e-2, 1.0, 1e3):
        y = ball_maximum(hessian, g, radius)
        assert np.linalg.norm(y) <= radius * (1 + 1e-9)
        value = 0.5 * y @ hessian @ y + g @ y
        x = rng.normal(size=(2000, 6))
        x *= radius * rng.uniform(size=(2000, 1)) ** (1 / 6) / np.linalg.norm(x, axis=1, keepdims=True)
        others = 0.5 * np.einsum('ni,ij,nj->n', x, hessian, x) + x @ g
        assert value >= others.max() - 1e-9 * max(1.0, abs(value))
        eta = float(np.median((g + hessian @ y)[np.abs(y) > 1e-9 * radius]
                              / y[np.abs(y) > 1e-9 * radius])) if np.any(y) else 0.0
        np.testing.assert_allclose(eta * y - hessian @ y, g, rtol=1e-6, atol=1e-6 * np.abs(g).max())
        assert np.linalg.eigvalsh(eta * np.eye(6) - hessian)[0] >= -1e-8 * max(1.0, eta)
        assert eta >= -1e-9 and (eta <= 1e-9 or abs(np.linalg.norm(y) - radius) <= 1e-8 * radius)


def test_the_features_are_the_gathered_products_in_the_gathers_memory_layout():
    """quadratic_features writes its products a block at a time; the array must hold the
    numbers, signs and memory layout numpy's gather of column pairs gives, for C-,
    Fortran-ordered and strided z (the BLAS calls after it round by layout)."""
    rng = np.random.default_rng(5)
    for d in (1, 2, 3, 10, 17, 30):
        for n in (0, 1, 2, 7, 40):
            z = rng.normal(size=(n, d)) * 10.0 ** rng.uniform(-3, 3, size=(n, d))
            for shown in (z, np.asfortranarray(z), np.hstack([z, -z])[:, ::2], z[::2],
                          np.asfortranarray(z)[::2], np.asfortranarray(np.hstack([z, z]))[:, ::2]):
                rows, cols = np.triu_indices(d)
                gathered = np.hstack([shown[:, rows] * shown[:, cols], shown, np.ones((len(shown), 1))])
                got = quadratic_features(shown)
                assert np.array_equal(got, gathered) and got.strides == gathered.strides
                assert np.array_equal(np.signbit(got), np.signbit(gathered))


@pytest.mark.parametrize('d, n', [(13, 60), (30, 100), (70, 150)])
def test_the_kernel_gram_is_the_centred_features_product(d, n):
    """The sample-space fit takes X X^T from the kernel of quadratic features, centred
    in sample space: the product of the explicitly centred features to rounding, also
    for samples off the current Gaussian's centre."""
    from throw_learner.algorithms.quadratic import centred_kernel

    rng = np.random.default_rng(n)
    z = rng.normal(size=(n, d)) * 2.0 + rng.normal(size=d)
    w = rng.uniform(0.1, 2.0, n)
    features = quadratic_features(z)[:, :-1]
    centred = features - (w @ features) / w.sum()
    explicit = centred @ centred.T
    assert np.abs(centred_kernel(z, w) - explicit).max() < 1e-12 * np.abs(explicit).max()


def test_a_kernel_system_positive_definite_only_to_rounding_is_still_solved():
    """Samples far out (the kernel grows as |z|^4) and repeated drown a ridge of 1e-6, and
    Cholesky fails on the rounding; the fit falls back to the system's eigenbasis and
    fits what the samples resolve: at each repeated sample, the mean of its returns."""
    from throw_learner.algorithms.quadratic import KernelDual, quadratic_size

    rng = np.random.default_rng(5)
    d = 30
    z = np.vstack([rng.normal(size=(20, d)) * 300] * 3)
    y = rng.normal(size=len(z))
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(KernelDual(z, 1e-6, np.ones(len(z))).matrix(1e-6))
    quad, lin, c = fit_quadratic(z, y, 1e-6)
    assert len(z) < quadratic_size(d)
    fitted = np.einsum('ni,ij,nj->n', z, quad, z) + z @ lin + c
    np.testing.assert_allclose(fitted[:20], y.reshape(3, 20).mean(axis=0), atol=0.05)


@pytest.mark.parametrize('d, blocks', [(6, 1), (6, 2), (12, 3), (70, 2)])
def test_block_features_span_the_quadratics_with_no_products_across_blocks(d, blocks):
    from throw_learner.algorithms.quadratic import block_features, block_quadratic_of, block_size

    rng = np.random.default_rng(d)
    z = rng.normal(size=(9, d))
    phi = block_features(z, blocks)
    assert phi.shape == (9, block_size(d, blocks))
    coef = rng.normal(size=phi.shape[1])
    quad, lin, const = block_quadratic_of(coef, d, blocks)
    np.testing.assert_allclose(phi @ coef, np.einsum('ni,ij,nj->n', z, quad, z) + z @ lin + const,
                               rtol=1e-12, atol=1e-12)
    width = d // blocks
    joint = np.arange(d) // width
    assert np.all(quad[joint[:, None] != joint[None, :]] == 0)
    assert np.all(quad[joint[:, None] == joint[None, :]] != 0)
    if blocks == 1:
        np.testing.assert_array_equal(phi, quadratic_features(z))


def test_a_folded_factor_solves_the_least_squares_of_every_row():
    """fold_rows's QR update and back_substitution give what lstsq gives of all the rows,
    with or without a residual left (back substitution's two ways)."""
    from throw_learner.algorithms.quadratic import back_substitution, fold_rows, solve_factor

    rng = np.random.default_rng(5)
    a = rng.normal(size=(120, 40))
    for y in (rng.normal(size=120), a @ rng.normal(size=40)):
        rows = np.hstack([a, y[:, None]])
        factor = np.linalg.qr(rows[:45], mode='r')
        for start in range(45, 120, 25):
            factor = fold_rows(factor, rows[start:start + 25])
        want = np.linalg.lstsq(a, y, rcond=None)[0]
        np.testing.assert_allclose(np.abs(factor), np.abs(np.linalg.qr(rows, mode='r')),
                                   rtol=1e-9, atol=1e-9)
        for got in (back_substitution(factor, 40)[:, 0], solve_factor(factor, 40, True)[:, 0]):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    exact = np.zeros((41, 41))
    exact[:40, :40], exact[:40, 40] = np.triu(rng.normal(size=(40, 40))) + 5 * np.eye(40), 1.0
    np.testing.assert_allclose(back_substitution(exact, 40)[:, 0],
                               np.linalg.solve(exact[:40, :40], exact[:40, 40]), rtol=1e-10)
