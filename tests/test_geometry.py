"""Geometry: known answers (exact recovery, H&Z tables), invariants and malformed input."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.geometry import (
    affine_transform,
    algebraic_error,
    camera_matrix_dlt,
    chain_homographies,
    compose,
    epipolar_sampson_error,
    find_affine,
    find_fundamental,
    find_homography,
    fundamental_matrix,
    homography_dlt,
    homography_inhomogeneous,
    inlier_threshold,
    invert,
    ransac_trials,
    refine_homography,
    reprojection_error,
    sampson_error,
    symmetric_transfer_error,
    transfer_error,
    warp_image,
    warp_points,
)

H_TRUE = np.array([[1.05, 0.08, 12.0], [-0.04, 0.97, -7.0], [2e-4, -1e-4, 1.0]])


def _relative(A: np.ndarray, B: np.ndarray) -> float:
    A, B = A / np.linalg.norm(A), B / np.linalg.norm(B)
    return float(min(np.linalg.norm(A - B), np.linalg.norm(A + B)))


def _points(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform((0, 0), (640, 480), (n, 2))


@pytest.mark.parametrize("n", [4, 200])
@pytest.mark.parametrize("normalize", [True, False])
def test_dlt_recovers_a_homography_exactly(n, normalize):
    src = _points(n)
    H = homography_dlt(src, warp_points(H_TRUE, src), normalize=normalize)
    assert _relative(H, H_TRUE) <= 1e-9
    assert H[2, 2] == 1.0


def test_inhomogeneous_and_weighted_forms_agree_on_exact_data():
    src = _points(30, 1)
    dst = warp_points(H_TRUE, src)
    assert _relative(homography_inhomogeneous(src, dst), H_TRUE) <= 1e-9
    weights = np.random.default_rng(2).uniform(0.1, 2, 30)
    assert _relative(homography_dlt(src, dst, weights=weights), H_TRUE) <= 1e-9


def test_normalised_dlt_is_invariant_to_similarities_of_the_input():
    rng = np.random.default_rng(3)
    src = _points(50, 4)
    dst = warp_points(H_TRUE, src) + rng.normal(0, 1.0, (50, 2))
    H = homography_dlt(src, dst)
    c, s = np.cos(0.7), np.sin(0.7)
    T = np.array([[3 * c, -3 * s, 400.0], [3 * s, 3 * c, -250.0], [0, 0, 1]])
    U = np.array([[0.2 * c, 0.2 * s, -5.0], [-0.2 * s, 0.2 * c, 9.0], [0, 0, 1]])
    H2 = homography_dlt(warp_points(T, src), warp_points(U, dst))
    # H&Z Result 4.4: the normalised DLT commutes with similarities: H2 = U H T^-1
    assert _relative(H2, U @ H @ np.linalg.inv(T)) < 1e-9
    # the unnormalised DLT does not (H&Z sec. 4.4.1)
    H3 = homography_dlt(warp_points(T, src), warp_points(U, dst), normalize=False)
    H0 = homography_dlt(src, dst, normalize=False)
    assert _relative(H3, U @ H0 @ np.linalg.inv(T)) > 1e-6


def test_ransac_trials_reproduce_hartley_zisserman_table_4_3():
    outliers = [0.05, 0.10, 0.20, 0.25, 0.30, 0.40, 0.50]
    assert [ransac_trials(1 - e, 4, 0.99) for e in outliers] == [3, 5, 9, 13, 17, 34, 72]
    assert [ransac_trials(1 - e, 2, 0.99) for e in outliers] == [2, 3, 5, 6, 7, 11, 17]  # s = 2 row
    assert ransac_trials(1.0, 4) == 1
    with pytest.raises(ValueError, match="inlier_ratio"):
        ransac_trials(1.5, 4)


def test_chi_square_thresholds_follow_table_4_2():
    assert inlier_threshold(2.0, 1) ** 2 == pytest.approx(3.84 * 4, abs=0.01)
    assert inlier_threshold(1.0, 2) ** 2 == pytest.approx(5.99, abs=0.01)
    assert inlier_threshold(1.0, 3) ** 2 == pytest.approx(7.81, abs=0.01)


def test_errors_vanish_on_exact_data_and_are_consistent():
    src = _points(40, 5)
    dst = warp_points(H_TRUE, src)
    for error in (transfer_error, symmetric_transfer_error, sampson_error, algebraic_error):
        assert error(H_TRUE, src, dst).max() < 1e-16 * 1e6
    noisy = dst + np.random.default_rng(6).normal(0, 1, dst.shape)
    transfer = transfer_error(H_TRUE, src, noisy)
    assert np.allclose(transfer, ((noisy - dst) ** 2).sum(axis=1))
    assert np.allclose(symmetric_transfer_error(H_TRUE, src, noisy), transfer + transfer_error(invert(H_TRUE), noisy, src))


def test_sampson_error_agrees_with_the_reprojection_error_for_small_noise():
    rng = np.random.default_rng(7)
    src = _points(100, 8) + rng.normal(0, 0.3, (100, 2))
    dst = warp_points(H_TRUE, _points(100, 8)) + rng.normal(0, 0.3, (100, 2))
    gold = reprojection_error(H_TRUE, src, dst)
    sampson = sampson_error(H_TRUE, src, dst)
    assert np.allclose(sampson, gold.errors, rtol=1e-3, atol=1e-8)
    assert np.allclose(warp_points(H_TRUE, gold.src), gold.dst)  # corrected points match exactly
    # the corrected points are the closest consistent pair: never farther than the transfer error
    assert (gold.errors <= transfer_error(H_TRUE, src, dst) + 1e-9).all()


def test_mahalanobis_forms_scale_with_the_covariance():
    src = _points(10, 9)
    dst = warp_points(H_TRUE, src) + 1.0
    plain = transfer_error(H_TRUE, src, dst)
    assert np.allclose(transfer_error(H_TRUE, src, dst, cov_dst=4 * np.eye(2)), plain / 4)
    assert np.allclose(sampson_error(H_TRUE, src, dst, cov_src=2 * np.eye(2), cov_dst=2 * np.eye(2)), sampson_error(H_TRUE, src, dst) / 2)
    with pytest.raises(ValueError, match="positive definite"):
        transfer_error(H_TRUE, src, dst, cov_dst=-np.eye(2))


@pytest.mark.parametrize("error", ["sampson", "symmetric", "reprojection"])
def test_refinement_reduces_the_geometric_error(error):
    rng = np.random.default_rng(10)
    clean = _points(60, 11)
    src = clean + rng.normal(0, 0.5, clean.shape)
    dst = warp_points(H_TRUE, clean) + rng.normal(0, 0.5, clean.shape)
    start = homography_dlt(src, dst)
    refined = refine_homography(start, src, dst, error=error)
    cost = {"sampson": sampson_error, "symmetric": symmetric_transfer_error, "reprojection": lambda H, s, d: reprojection_error(H, s, d).errors}[error]
    assert cost(refined, src, dst).sum() <= cost(start, src, dst).sum() + 1e-9
    assert _relative(refined, H_TRUE) < 1e-2


def test_fundamental_matrix_satisfies_the_epipolar_constraint_and_has_rank_2():
    rng = np.random.default_rng(12)
    X = np.column_stack([rng.uniform(-2, 2, 50), rng.uniform(-2, 2, 50), rng.uniform(4, 8, 50)])
    K = np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]])
    R = np.array([[np.cos(0.2), 0, np.sin(0.2)], [0, 1, 0], [-np.sin(0.2), 0, np.cos(0.2)]])
    P1 = K @ np.hstack([np.eye(3), np.zeros((3, 1))])
    P2 = K @ np.hstack([R, [[-1.0], [0.1], [0.2]]])
    project = lambda P: (np.column_stack([X, np.ones(50)]) @ P.T)[:, :2] / (np.column_stack([X, np.ones(50)]) @ P.T)[:, 2:]  # noqa: E731
    x1, x2 = project(P1), project(P2)
    F = fundamental_matrix(x1, x2)
    h1, h2 = np.column_stack([x1, np.ones(50)]), np.column_stack([x2, np.ones(50)])
    assert np.abs(np.einsum("ni,ij,nj->n", h2, F, h1)).max() < 1e-9
    assert np.linalg.matrix_rank(F, tol=1e-10) == 2
    assert epipolar_sampson_error(F, x1, x2).max() < 1e-12
    # camera DLT recovers P up to scale (H&Z Alg. 7.1)
    assert _relative(camera_matrix_dlt(X, x2), P2) < 1e-9
    # robust version with outliers
    x2_bad = x2.copy()
    x2_bad[:10] = rng.uniform(0, 640, (10, 2))
    result = find_fundamental(x1, x2_bad, sigma=0.5, rng=0)
    assert result.ok and not result.inliers[:10].any() and result.inliers[10:].all()


def test_affine_fit_exact_and_robust():
    src = _points(100, 13)
    A = np.array([[0.9, -0.2, 30.0], [0.1, 1.1, -4.0], [0, 0, 1]])
    dst = warp_points(A, src)
    assert np.allclose(affine_transform(src[:3], dst[:3]), A)
    dst[:40] += np.random.default_rng(14).uniform(20, 80, (40, 2))
    result = find_affine(src, dst, rng=1)
    assert result.ok and np.allclose(result.A, A, atol=1e-9) and result.n_inliers == 60


@pytest.mark.parametrize("method", ["magsac", "lo-ransac", "msac", "ransac"])
@pytest.mark.parametrize("outliers", [0.2, 0.5, 0.8])
def test_find_homography_with_outliers(method, outliers):
    rng = np.random.default_rng(15)
    src = _points(500, 16)
    dst = warp_points(H_TRUE, src) + rng.normal(0, 1.0, src.shape)
    bad = np.arange(500) < int(outliers * 500)
    dst[bad] = rng.uniform((0, 0), (640, 480), (bad.sum(), 2))
    result = find_homography(src, dst, method=method, rng=17)
    assert result.ok and result.reason == ""
    error = np.linalg.norm(warp_points(result.H, src[~bad]) - warp_points(H_TRUE, src[~bad]), axis=1)
    assert np.median(error) < 0.3
    assert (result.inliers & ~bad).sum() >= 0.97 * (~bad).sum() and (result.inliers & bad).sum() <= 2
    assert result.residuals.shape == (500,) and result.iterations >= 1


def test_prosac_ordering_finds_the_model_with_fewer_samples():
    rng = np.random.default_rng(18)
    src = _points(1000, 19)
    dst = warp_points(H_TRUE, src) + rng.normal(0, 0.5, src.shape)
    bad = rng.random(1000) < 0.85
    dst[bad] = rng.uniform((0, 0), (640, 480), (bad.sum(), 2))
    scores = np.where(bad, rng.uniform(0, 1, 1000), rng.uniform(0.5, 1.5, 1000))  # good matches score higher
    plain = find_homography(src, dst, rng=20)
    guided = find_homography(src, dst, scores=scores, rng=20)
    assert plain.ok and guided.ok
    assert guided.iterations < plain.iterations
    assert np.median(np.linalg.norm(warp_points(guided.H, src[~bad]) - warp_points(H_TRUE, src[~bad]), axis=1)) < 0.3


def test_robust_fit_is_reproducible_with_a_seed():
    src = _points(300, 21)
    dst = warp_points(H_TRUE, src)
    dst[:100] = _points(100, 22)
    a, b = find_homography(src, dst, rng=5), find_homography(src, dst, rng=5)
    assert np.array_equal(a.H, b.H) and a.iterations == b.iterations


def test_failures_are_reported_not_raised():
    src = _points(3)
    result = find_homography(src, src)
    assert not result and result.H is None and "at least 4" in result.reason
    line = np.column_stack([np.linspace(0, 100, 50), np.linspace(0, 50, 50)])
    result = find_homography(line, line + 1)
    assert not result.ok and "degenerate" in result.reason
    same = np.repeat([[5.0, 5.0]], 20, axis=0)
    assert not find_homography(same, same).ok
    noise = _points(200, 23), _points(200, 24)
    result = find_homography(*noise, rng=0, max_iterations=500)
    assert not result.ok and "no consensus" in result.reason
    with pytest.raises(ValueError, match="degenerate"):
        homography_dlt(line, line + 1)


@pytest.mark.parametrize(
    ("src", "dst", "match"),
    [
        (np.zeros((10, 3)), np.zeros((10, 2)), r"src must have shape \(N, 2\)"),
        (np.zeros((10, 2)), np.zeros((9, 2)), "same number of points"),
        (np.full((10, 2), np.nan), np.zeros((10, 2)), "src must be finite"),
    ],
)
def test_malformed_input_raises_naming_the_argument(src, dst, match):
    with pytest.raises(ValueError, match=match):
        find_homography(src, dst)
    with pytest.raises(ValueError, match=match):
        homography_dlt(src, dst)


def test_bad_settings_raise():
    src = _points(10)
    with pytest.raises(ValueError, match="method must be one of"):
        find_homography(src, src, method="lmeds")
    with pytest.raises(ValueError, match="sigma must be positive"):
        find_homography(src, src, sigma=0)
    with pytest.raises(ValueError, match="scores must be 10 finite values"):
        find_homography(src, src, scores=np.ones(3))
    with pytest.raises(ValueError, match="fewer than 4|at least 4"):
        homography_dlt(src[:3], src[:3])


def test_compose_invert_chain_and_warp_image():
    A = np.array([[1, 0, 3.0], [0, 1, -2], [0, 0, 1]])
    p = _points(5)
    assert np.allclose(warp_points(compose(H_TRUE, A), p), warp_points(A, warp_points(H_TRUE, p)))
    assert np.allclose(compose(H_TRUE, invert(H_TRUE)), np.eye(3))
    pairwise = np.stack([H_TRUE, A, H_TRUE])
    chain = chain_homographies(pairwise, reference=1)
    assert np.allclose(chain[1], np.eye(3))
    assert np.allclose(warp_points(chain[3], p), warp_points(invert(A), warp_points(invert(H_TRUE), p)))
    assert np.allclose(warp_points(chain[0], p), warp_points(H_TRUE, p))
    image = np.zeros((40, 60), np.float32)
    image[10:20, 10:30] = 1.0
    moved = warp_image(image, A)
    assert np.array_equal(moved[8:18, 13:33], image[10:20, 10:30])
    with pytest.raises(ValueError, match="singular"):
        invert(np.zeros((3, 3)))


@pytest.mark.real_data
@pytest.mark.parametrize("name", ["adam", "boat", "city", "graf"])
def test_cmp_pairs_from_tentative_matches(data_root, name):
    from kinetrack.datasets import read_homography_pair

    pair = read_homography_pair(data_root / "homography" / "homogr", name)
    assert np.abs(warp_points(pair.H_ba, pair.true_b) - pair.true_a).max() < 1e-6  # the model maps B -> A
    result = find_homography(pair.tentative_b, pair.tentative_a, rng=0)
    assert result.ok
    error = np.linalg.norm(warp_points(result.H, pair.true_b) - pair.true_a, axis=1).mean()
    assert error < 3.5  # recorded 2026-12: adam 0.99, boat 2.3-3.0, city 0.68, graf 1.5 px


# --- the compiled paths of the robust estimator (geometry._kernels) against numpy's ------------


def _scene(seed: int = 3, n: int = 300, outliers: float = 0.4):
    rng = np.random.default_rng(seed)
    src = rng.uniform(0, 640, (n, 2))
    dst = warp_points(H_TRUE, src) + rng.normal(0, 1.0, (n, 2))
    bad = rng.random(n) < outliers
    dst[bad] = rng.uniform(0, 640, (int(bad.sum()), 2))
    return src, dst


class _ProtocolOnly:
    """A homography model that offers the engine only the RobustModel protocol: none of the
    compiled shortcuts (total_losses, hypotheses, irls_step), so the numpy path runs."""

    def __init__(self, model):
        self._model = model
        self.sample_size, self.n_points, self.codimension = model.sample_size, model.n_points, model.codimension
        self.degenerate, self.fit_minimal, self.fit_weighted, self.residuals = model.degenerate, model.fit_minimal, model.fit_weighted, model.residuals
        self.polish = model.polish


@pytest.mark.parametrize("method", ["magsac", "lo-ransac", "msac", "ransac"])
def test_the_compiled_engine_finds_what_the_numpy_path_finds(method):
    from kinetrack.geometry import HomographyModel, ransac

    src, dst = _scene()
    fast = ransac(HomographyModel(src, dst), method=method, rng=5)
    plain = ransac(_ProtocolOnly(HomographyModel(src, dst)), method=method, rng=5)
    assert fast.ok and plain.ok
    assert fast.iterations == plain.iterations
    np.testing.assert_array_equal(fast.inliers, plain.inliers)
    assert _relative(fast.model, plain.model) < 1e-9
    assert fast.score == pytest.approx(plain.score, rel=1e-9)


def test_batch_scores_match_the_losses_and_abandon_only_losers():
    from kinetrack.geometry import HomographyModel
    from kinetrack.geometry._ransac import _Scorer

    src, dst = _scene()
    model = HomographyModel(src, dst)
    rng = np.random.default_rng(0)
    samples = rng.integers(0, len(src), (64, 4))
    hypotheses = model.fit_minimal(samples[~model.degenerate(samples)])
    for method in ("magsac", "msac", "ransac"):
        scorer = _Scorer(method, 1.0, 2)
        full = scorer.loss(model.residuals(hypotheses)).sum(axis=1)
        for bound in (np.inf, float(np.quantile(full, 0.3)), float(full.min()) / 2):
            cut = model.total_losses(hypotheses, scorer.params, bound)
            assert np.all(cut <= full * (1 + 1e-9))  # partial totals at most
            complete = np.isclose(cut, full, rtol=1e-9)
            assert np.all(cut[~complete] > min(bound, full.min()))  # abandoned only once above the best or the bound
            if bound > full.min():
                assert int(np.argmin(cut)) == int(np.argmin(full)) and complete[np.argmin(full)]


def test_compiled_minimal_fits_are_those_of_the_usable_samples():
    from kinetrack.geometry import HomographyModel

    src, dst = _scene(n=50)
    src[:3] = [[10, 10], [20, 20], [30, 30]]  # collinear: every sample holding the three is degenerate
    model = HomographyModel(src, dst)
    samples = np.random.default_rng(1).integers(0, len(src), (500, 4))
    samples[:20, :3] = [0, 1, 2]
    expected = model.fit_minimal(samples[~model.degenerate(samples)])
    got = model.hypotheses(samples)
    assert len(got) == len(expected) and len(got) < 480
    for g, e in zip(got, expected):
        assert _relative(g, e) < 1e-8


def test_compiled_normal_matrix_irls_step_and_normalisation_match_numpy():
    from kinetrack.geometry import HomographyModel
    from kinetrack.geometry._dlt import homography_rows, similarity_normalization
    from kinetrack.geometry._kernels import (
        homography_normal_matrix,
        normalise_points,
        repeated_rows,
    )
    from kinetrack.geometry._ransac import _Scorer

    src, dst = _scene()
    w = np.random.default_rng(2).random(len(src))
    w[:30] = 0.0
    A = homography_rows(src, dst)
    np.testing.assert_allclose(homography_normal_matrix(src, dst, w), (A * np.repeat(w, 2)[:, None]).T @ A, rtol=1e-10, atol=1e-6)
    model = HomographyModel(src, dst)
    scorer = _Scorer("magsac", 1.0, 2)
    h, r2, total, weights = model.irls_step(w, scorer.params)
    assert _relative(h, model.fit_weighted(w)) < 1e-9
    np.testing.assert_allclose(r2, model.residuals(h[None])[0], rtol=1e-10)
    assert total == pytest.approx(float(scorer.loss(r2).sum()), rel=1e-10)
    np.testing.assert_allclose(weights, scorer.weights(r2), atol=1e-12)
    points, T = normalise_points(src)
    np.testing.assert_allclose(T, similarity_normalization(src), rtol=1e-12)
    np.testing.assert_allclose(points, src @ T[:2, :2].T + T[:2, 2], rtol=1e-12, atol=1e-12)
    samples = np.array([[0, 1, 2, 3], [4, 5, 4, 6], [7, 8, 9, 9], [1, 2, 3, 4]])
    np.testing.assert_array_equal(repeated_rows(samples), [1, 2])


def test_polish_reaches_the_least_squares_transfer_fit():
    """Gauss-Newton on the transfer error: at its end the gradient J^T r vanishes, and on exact
    data it returns the true homography."""
    from kinetrack.geometry import HomographyModel
    from kinetrack.geometry._kernels import transfer_normal_equations

    rng = np.random.default_rng(4)
    src = rng.uniform(0, 640, (200, 2))
    dst = warp_points(H_TRUE, src) + rng.normal(0, 1.0, (200, 2))
    model = HomographyModel(src, dst)
    start = model.fit_weighted(np.ones(200))
    polished = model.polish(start / start[2, 2], np.ones(200, bool))
    h = (polished / polished[2, 2]).ravel()[:8]
    cost, JtJ, Jtr = transfer_normal_equations(h, model._src, model._dst)
    linear = transfer_normal_equations((start / start[2, 2]).ravel()[:8], model._src, model._dst)[0]
    assert cost < linear and np.linalg.norm(Jtr) < 1e-6 * np.linalg.norm(JtJ)
    exact = HomographyModel(src, warp_points(H_TRUE, src))
    start = exact.fit_weighted(np.ones(200))
    assert _relative(exact.to_matrix(exact.polish(start / start[2, 2], np.ones(200, bool))), H_TRUE) < 1e-9
