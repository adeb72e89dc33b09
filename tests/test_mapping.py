"""Gaussian-process mapping: covariances, exact and sparse GPs, classification, maps."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinetrack.mapping import (
    GPClassifier,
    GPRegressor,
    LogOddsGrid,
    Matern32,
    Matern52,
    OccupancyConfig,
    OccupancyMap,
    SemanticConfig,
    SemanticGrid,
    SemanticMap,
    SparseCovariance,
    SparseGP,
    SquaredExponential,
    scans_to_samples,
)

KERNELS = [
    SquaredExponential(0.8, 1.5),
    SquaredExponential([0.5, 1.7], 2.0),
    Matern32(1.3, 0.7),
    Matern52([0.6, 1.1], 1.2),
    SparseCovariance(2.5, 1.5),
    SparseCovariance([2.0, 3.0]),
    SquaredExponential(1.0) + Matern32(2.0, 0.5),
    SquaredExponential(1.0) * Matern52([1.0, 2.0]),
    3.0 * Matern32(0.9),
]


@pytest.fixture()
def data2d():
    rng = np.random.default_rng(0)
    X = rng.uniform(-3, 3, (50, 2))
    return X, np.sin(X[:, 0]) + 0.1 * rng.normal(size=50), rng.uniform(-3, 3, (25, 2))


@pytest.mark.parametrize("kernel", KERNELS, ids=repr)
def test_gradient_matches_finite_differences(kernel, data2d):
    X = data2d[0][:20]
    theta, G = kernel.theta, kernel.gradient(X)
    eps = 1e-6
    fd = np.stack([(kernel.with_theta(theta + e)(X) - kernel.with_theta(theta - e)(X)) / (2 * eps) for e in np.eye(len(theta)) * eps], 2)
    np.testing.assert_allclose(G, fd, atol=1e-6)


@pytest.mark.parametrize("kernel", KERNELS, ids=repr)
def test_covariance_is_positive_semidefinite_and_symmetric(kernel):
    X = np.random.default_rng(1).uniform(-5, 5, (120, 2))
    K = kernel(X)
    np.testing.assert_allclose(K, K.T, atol=1e-12)
    assert np.linalg.eigvalsh(K).min() > -1e-8 * len(X)
    np.testing.assert_allclose(np.diag(K), kernel.diag(X), atol=1e-12)


def test_sparse_covariance_is_exactly_zero_beyond_support():
    k = SparseCovariance(1.5, 2.0)
    X = np.array([[0.0, 0.0]])
    d = np.array([[1.49, 0.0], [1.5, 0.0], [1.51, 0.0], [0.0, 3.0], [10.0, 10.0]])
    K = k(X, d)[0]
    assert K[0] > 0 and np.all(K[1:] == 0.0)
    assert np.all(k.gradient(np.vstack([X, d[1:]]))[0, 1:] == 0.0)


def test_kernel_rejects_bad_hyperparameters():
    with pytest.raises(ValueError, match="length_scale"):
        SquaredExponential(-1.0)
    with pytest.raises(ValueError, match="variance"):
        Matern32(1.0, 0.0)
    with pytest.raises(ValueError, match="X must be finite"):
        SquaredExponential()(np.array([[0.0, np.nan]]))


def test_regressor_equals_scikit_learn_for_fixed_hyperparameters(data2d):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern

    X, y, Xs = data2d
    for ours, theirs in [
        (SquaredExponential(0.8, 1.5), ConstantKernel(1.5) * RBF(0.8)),
        (Matern52([0.6, 1.1], 1.2), ConstantKernel(1.2) * Matern([0.6, 1.1], nu=2.5)),
        (Matern32(1.3, 0.7), ConstantKernel(0.7) * Matern(1.3, nu=1.5)),
    ]:
        gp = GPRegressor(ours, noise=0.01, optimize=False, jitter=0.0).fit(X, y)
        sk = GaussianProcessRegressor(theirs, alpha=0.01, optimizer=None).fit(X, y)
        mean, var = gp.predict(Xs)
        sk_mean, sk_std = sk.predict(Xs, return_std=True)
        np.testing.assert_allclose(mean, sk_mean, atol=1e-6)
        np.testing.assert_allclose(var, sk_std**2, atol=1e-6)
        assert gp.log_marginal_likelihood_ == pytest.approx(sk.log_marginal_likelihood_value_, abs=1e-6)


def test_regressor_marginal_likelihood_gradient_and_optimisation(data2d):
    X, y, _ = data2d
    gp = GPRegressor(Matern52([0.8, 1.2], 1.0), noise=0.05, optimize=False).fit(X, y)
    theta = np.r_[gp.kernel_.theta, np.log(gp.noise_)]
    lml, grad = gp.log_marginal_likelihood(theta, gradient=True)
    eps = 1e-6
    fd = [(gp.log_marginal_likelihood(theta + e) - gp.log_marginal_likelihood(theta - e)) / (2 * eps) for e in np.eye(len(theta)) * eps]
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-5)
    fitted = GPRegressor(Matern52([0.8, 1.2], 1.0), noise=0.05, restarts=1, rng=0).fit(X, y)
    assert fitted.log_marginal_likelihood_ > lml + 1.0
    # the true noise is 0.01 (sd 0.1)
    assert 0.002 < fitted.noise_ < 0.05


def test_regressor_clear_errors():
    X = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match=r"duplicate points \(rows 0 and 2\)"):
        GPRegressor(SquaredExponential(), noise=0.0, optimize=False, jitter=0.0).fit(X, [1.0, 2.0, 3.0])
    # with noise, repeated measurements are legitimate
    GPRegressor(SquaredExponential(), noise=0.1, optimize=False).fit(X, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="X must be finite; row 1"):
        GPRegressor().fit(np.array([[0.0], [np.nan]]), [0.0, 1.0])
    with pytest.raises(ValueError, match="y must be finite"):
        GPRegressor().fit(np.array([[0.0], [1.0]]), [0.0, np.inf])
    with pytest.raises(ValueError, match=r"y must have shape \(2,\)"):
        GPRegressor().fit(np.array([[0.0], [1.0]]), [0.0])
    with pytest.raises(RuntimeError, match="not fitted"):
        GPRegressor().predict(np.zeros((1, 1)))


def test_classifier_equals_scikit_learn_for_fixed_kernel(data2d):
    from sklearn.gaussian_process import GaussianProcessClassifier
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    X, _, Xs = data2d
    y = X[:, 0] * X[:, 1] > 0
    ours = GPClassifier(SquaredExponential(1.0, 4.0), optimize=False).fit(X, y)
    theirs = GaussianProcessClassifier(ConstantKernel(4.0) * RBF(1.0), optimizer=None).fit(X, y)
    np.testing.assert_allclose(ours.predict_proba(Xs), theirs.predict_proba(Xs)[:, 1], atol=1e-4)
    assert ours.log_marginal_likelihood_ == pytest.approx(theirs.log_marginal_likelihood_value_, abs=1e-6)


@pytest.mark.parametrize("likelihood", ["logistic", "probit"])
def test_classifier_laplace_gradient_matches_finite_differences(likelihood, data2d):
    X, _, _ = data2d
    y = X[:, 0] * X[:, 1] > 0
    gpc = GPClassifier(SquaredExponential([1.0, 0.7], 4.0), likelihood=likelihood, optimize=False).fit(X, y)
    theta = gpc.kernel_.theta
    _, grad = gpc.log_marginal_likelihood(theta, gradient=True)
    eps = 1e-6
    fd = [(gpc.log_marginal_likelihood(theta + e) - gpc.log_marginal_likelihood(theta - e)) / (2 * eps) for e in np.eye(3) * eps]
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-5)


def test_classifier_optimises_to_scikit_learns_optimum(data2d):
    from sklearn.gaussian_process import GaussianProcessClassifier
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    X, _, _ = data2d
    y = X[:, 0] > 0.3
    ours = GPClassifier(SquaredExponential(1.0, 1.0)).fit(X, y)
    theirs = GaussianProcessClassifier(ConstantKernel(1.0) * RBF(1.0)).fit(X, y)
    assert ours.log_marginal_likelihood_ >= theirs.log_marginal_likelihood_value_ - 1e-3
    with pytest.raises(ValueError, match="binary"):
        GPClassifier().fit(X, np.arange(len(X)) % 3)


def test_fitc_with_inducing_points_at_the_data_is_the_exact_gp(data2d):
    X, y, Xs = data2d
    exact = GPRegressor(SquaredExponential(0.8, 1.5), noise=0.01, optimize=False).fit(X, y)
    fitc = SparseGP(SquaredExponential(0.8, 1.5), inducing=X, noise=0.01).fit(X, y)
    m1, v1 = exact.predict(Xs)
    m2, v2 = fitc.predict(Xs)
    np.testing.assert_allclose(m2, m1, atol=1e-5)
    np.testing.assert_allclose(v2, v1, atol=1e-5)
    assert fitc.log_marginal_likelihood_ == pytest.approx(exact.log_marginal_likelihood_, abs=1e-4)


def test_fitc_with_few_inducing_points_approximates_a_smooth_function():
    X = np.linspace(0, 10, 2000)[:, None]
    y = np.sin(X[:, 0])
    sgp = SparseGP(SquaredExponential(1.0), inducing=30, noise=1e-3, rng=0).fit(X, y)
    mean, var = sgp.predict(np.array([[2.0], [7.5], [40.0]]))
    assert np.abs(mean[:2] - np.sin([2.0, 7.5])).max() < 0.02
    assert var[2] > 0.9 and var[0] < 0.01  # far from the data: the prior again


def test_scans_to_samples_geometry():
    poses = np.array([[1.0, 2.0, np.pi / 2]])
    scan = np.array([[2.0, 0.0]])  # 2 m straight ahead = +y in the world
    s = scans_to_samples(poses, [scan], free_spacing=0.5, free_margin=0.2)
    np.testing.assert_allclose(s.points[s.occupied], [[1.0, 4.0]], atol=1e-12)
    np.testing.assert_allclose(s.points[~s.occupied], [[1.0, 2.5], [1.0, 3.0], [1.0, 3.5]], atol=1e-12)
    far = scans_to_samples(poses, [np.array([[30.0, 0.0]])], free_spacing=5.0, max_range=10.0)
    assert not far.occupied.any() and len(far) == 2
    with pytest.raises(ValueError, match="poses must have shape"):
        scans_to_samples(np.zeros((1, 2)), [scan])


def _room(rng, n_scans=40):
    """A 6 m x 4 m room seen from random poses: walls are the ground truth."""
    poses, scans = [], []
    angles = np.linspace(-np.pi, np.pi, 90, endpoint=False)
    for _ in range(n_scans):
        x, y = rng.uniform([1, 1], [5, 3])
        d = np.stack([np.cos(angles), np.sin(angles)], 1)
        with np.errstate(divide="ignore"):
            tx = np.where(d[:, 0] > 0, (6 - x) / d[:, 0], np.where(d[:, 0] < 0, -x / d[:, 0], np.inf))
            ty = np.where(d[:, 1] > 0, (4 - y) / d[:, 1], np.where(d[:, 1] < 0, -y / d[:, 1], np.inf))
        r = np.minimum(tx, ty)
        poses.append([x, y, 0.0])
        scans.append(d * r[:, None])
    return np.array(poses), scans


def test_occupancy_map_finds_the_walls_and_knows_what_it_has_not_seen():
    poses, scans = _room(np.random.default_rng(0))
    s = scans_to_samples(poses, scans, free_spacing=0.2)
    m = OccupancyMap().fit(s.points, s.occupied)
    walls = np.array([[0.0, 2.0], [6.0, 1.0], [3.0, 0.0], [2.0, 4.0]])
    inside = np.array([[3.0, 2.0], [1.5, 1.5], [4.5, 2.5]])
    outside = np.array([[12.0, 12.0]])
    p, v = m.predict(np.vstack([walls, inside, outside]))
    assert np.all(p[:4] > 0.7) and np.all(p[4:7] < 0.1)
    # unexplored: the prior's variance; explored free space: far less, though the logistic
    # likelihood flattens where p is near 0, so a Laplace posterior keeps some latent variance
    assert v[7] == pytest.approx(m.kernel.variance)
    assert v[4:7].max() < 0.5 * v[7]
    raster = m.render(resolution=0.1)
    assert raster.probability.shape == raster.variance.shape
    assert 0.0 <= raster.probability.min() and raster.probability.max() <= 1.0


def test_occupancy_map_is_continuous_across_tile_borders_and_a_tile_alone_in_its_core():
    """The tiles are fused with weights that sum to 1 and fall smoothly to 0 across the band of
    margin / 2 either side of each border (the robust committee machine): no step where a
    band begins or ends (the plain committee's variance stepped there, so that the map's
    variance showed the tile grid), and inside a tile's core its own prediction."""
    from kinetrack.mapping._maps import _keys
    from kinetrack.mapping._sparse import fitc_predict

    poses, scans = _room(np.random.default_rng(0))
    s = scans_to_samples(poses, scans, free_spacing=0.2)
    m = OccupancyMap().fit(s.points, s.occupied)
    T, blend = m.tile_size, 0.5 * m.margin
    edges = np.array([k * T + d for k in (2, 3, 4) for d in (-blend, blend)])  # across x, at y = 2.45 (in a core)
    eps = 1e-7
    below, above = np.column_stack([edges - eps, np.full(6, 2.45)]), np.column_stack([edges + eps, np.full(6, 2.45)])
    (mb, vb), (ma, va) = m._latent(below), m._latent(above)
    line = np.column_stack([np.linspace(1.0, 5.0, 4001), np.full(4001, 2.45)])  # 1 mm apart
    ml, vl = m._latent(line)
    assert np.abs(va - vb).max() < 1e-3 * np.abs(np.diff(vl)).max()
    assert np.abs(ma - mb).max() < 1e-3 * np.abs(np.diff(ml[:, 0])).max()
    core = np.array([[3.5, 2.5], [1.4, 1.6]])  # farther than blend from every border
    mean, var = m._latent(core)
    for point, mu, v in zip(core, mean[:, 0], var):
        key = int(_keys(*np.floor(point[:, None] / T).astype(np.int64))[0])
        ref_mean, ref_var = fitc_predict(m.kernel_, m._tiles[key], point[None])
        assert mu == pytest.approx(ref_mean[0, 0] + m.prior_mean_[0], abs=1e-9) and v == pytest.approx(ref_var[0], rel=1e-9)


def test_occupancy_map_tile_is_the_exact_laplace_classifier():
    """One tile, one sample per cell, balanced labels (prior mean 0): the IRLS mode, its latent
    predictive mean and variance and its approximate evidence are GPML Alg. 3.1/3.2's."""
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 6, (50, 2))
    y = np.sin(X[:, 0]) + np.cos(X[:, 1]) > np.median(np.sin(X[:, 0]) + np.cos(X[:, 1]))
    kernel = Matern52(1.2, 3.0)
    m = OccupancyMap(OccupancyConfig(kernel=kernel, tile_size=10.0, margin=0.0, cell_size=1e-4)).fit(X, y)
    assert m.n_tiles == 1 and m.n_cells == 50 and m.prior_mean_[0] == 0.0
    exact = GPClassifier(kernel, optimize=False).fit(X, y)
    Xs = rng.uniform(0, 6, (40, 2))
    mean, var = m._latent(Xs)
    ref_mean, ref_var = exact.latent(Xs)
    np.testing.assert_allclose(mean[:, 0], ref_mean, atol=1e-4)
    np.testing.assert_allclose(var, ref_var, atol=1e-4)
    xy, _, [(key, idx)] = m._tile_groups()
    lml = m._tile_factor(m.kernel, None, key, xy[idx], m._cell_counts[idx])[1]
    assert lml == pytest.approx(exact.log_marginal_likelihood_, abs=1e-4)


def test_occupancy_map_update_refits_only_the_touched_tiles(tmp_path):
    poses, scans = _room(np.random.default_rng(1))
    s = scans_to_samples(poses, scans, free_spacing=0.2)
    m = OccupancyMap().fit(s.points, s.occupied)
    before = dict(m._tiles)
    p_before = m.predict(np.array([[8.0, 2.0]]))[0][0]
    # a new wall segment seen outside the room, in unexplored space
    extra = np.column_stack([np.full(20, 8.0), np.linspace(1.7, 2.3, 20)])
    m.update(extra, np.ones(20, bool))
    changed = [k for k in m._tiles if m._tiles[k] is not before.get(k)]
    assert 0 < len(changed) <= 4 < len(before)
    assert p_before < 0.5 < m.predict(np.array([[8.0, 2.0]]))[0][0]
    # save / load round trip gives the same map
    path = m.save(tmp_path / "map.npz")
    loaded = OccupancyMap.load(path)
    q = np.random.default_rng(2).uniform(0, 6, (200, 2))
    np.testing.assert_allclose(loaded.predict(q)[0], m.predict(q)[0], atol=1e-10)
    with pytest.raises(ValueError, match="not a SemanticMap"):
        SemanticMap.load(path)
    with np.load(path) as data:  # a map of the first format (the ±1 regression) is refused
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    arrays["meta"] = np.array(json.dumps({**meta, "format": "kinetrack-gp-map/1"}))
    np.savez(tmp_path / "old.npz", **arrays)
    with pytest.raises(ValueError, match=r"kinetrack-gp-map/1\), not a OccupancyMap \(kinetrack-gp-map/2"):
        OccupancyMap.load(tmp_path / "old.npz")
    ard = OccupancyMap(OccupancyConfig(kernel=SquaredExponential([0.2, 0.3]))).fit(s.points, s.occupied)
    again = OccupancyMap.load(ard.save(tmp_path / "ard.npz"))
    np.testing.assert_allclose(again.kernel.length_scale, [0.2, 0.3])
    np.testing.assert_allclose(again.predict(q)[0], ard.predict(q)[0], atol=1e-10)


def test_semantic_map_probabilities_are_normalised_and_right():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 3, (3000, 2))
    labels = np.digitize(pts[:, 0], [1.0, 2.0])
    m = SemanticMap(3).fit(pts, labels)
    q = rng.uniform(0, 3, (500, 2))
    p, _ = m.predict(q)
    np.testing.assert_allclose(p.sum(1), 1.0, atol=1e-12)
    away = np.abs(q[:, 0] - 1.0) > 0.2
    away &= np.abs(q[:, 0] - 2.0) > 0.2
    assert np.mean(p.argmax(1)[away] == np.digitize(q[away, 0], [1.0, 2.0])) > 0.98
    with pytest.raises(ValueError, match=r"labels must be integers in \[0, 3\)"):
        SemanticMap(3).fit(pts, labels + 1)


def test_maps_reject_bad_input():
    with pytest.raises(ValueError, match="points must be finite"):
        OccupancyMap().fit(np.array([[0.0, np.nan]]), np.array([True]))
    with pytest.raises(ValueError, match="labels must be bool or 0/1"):
        OccupancyMap().fit(np.zeros((2, 2)), np.array([0, 2]))
    with pytest.raises(ValueError, match="margin"):
        OccupancyConfig(tile_size=1.0, margin=2.0)
    with pytest.raises(ValueError, match="max_newton"):
        OccupancyConfig(max_newton=0)
    with pytest.raises(ValueError, match="noise"):
        SemanticConfig(noise=-1.0)
    with pytest.raises(TypeError, match="config must be a SemanticConfig"):
        SemanticMap(3, OccupancyConfig())
    with pytest.raises(RuntimeError, match="not fitted"):
        OccupancyMap().predict(np.zeros((1, 2)))


def test_grids():
    g = LogOddsGrid(resolution=0.1).integrate(np.zeros((3, 2)), np.array([[1.0, 0.05]] * 3))
    p, _ = g.predict(np.array([[0.55, 0.05], [1.0, 0.05], [-5.0, -5.0]]))
    assert p[0] == pytest.approx(1 / (1 + np.exp(1.2)))  # three rays: 3 x l_free
    assert p[1] == pytest.approx(1 / (1 + np.exp(-2.55)))  # three hits
    assert p[2] == 0.5
    sg = SemanticGrid(2, resolution=1.0).fit(np.array([[0.5, 0.5], [0.5, 0.6], [0.5, 0.7]]), np.array([1, 1, 0]))
    np.testing.assert_allclose(sg.predict(np.array([[0.2, 0.2]]))[0], [[1 / 3, 2 / 3]])


@pytest.mark.real_data
def test_intel_scans(data_root):
    from kinetrack.datasets import read_laser_scans

    scans = read_laser_scans(data_root / "mapping/intel/sample_Intel_dataset.mat")
    semantic = read_laser_scans(data_root / "mapping/intel/sample_Intel_dataset_semantic.mat")
    assert len(scans) == 743 and scans.poses.shape == (743, 3) and scans.classes is None
    assert sum(len(s) for s in scans.scans) == 130323
    labels = np.concatenate(semantic.classes)
    assert labels.min() == 1 and labels.max() == 6
    np.testing.assert_allclose(scans.world(100), semantic.world(100), atol=1e-12)


def test_fit_never_overwrites_the_constructor_arguments():
    """sklearn's contract: what ``fit`` learns ends in ``_`` (``kernel_``, ``noise_``)."""
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 4, (600, 2))
    labels = (np.hypot(xy[:, 0] - 2, xy[:, 1] - 2) < 1).astype(int)
    given = Matern52(length_scale=0.5, variance=2.0)
    m = OccupancyMap(OccupancyConfig(kernel=given, optimize=True, tile_size=2.0, margin=0.5, inducing_spacing=0.5, cell_size=0.1))
    m.fit(xy, labels)
    assert m.kernel is given and np.allclose(given.theta, Matern52(length_scale=0.5, variance=2.0).theta)
    assert not np.allclose(m.kernel_.theta, given.theta)  # the optimiser moved it, into kernel_
    again = OccupancyMap(OccupancyConfig(kernel=given, optimize=False, tile_size=2.0, margin=0.5, inducing_spacing=0.5, cell_size=0.1)).fit(xy, labels)
    assert again.kernel_ is given  # nothing learned: the constructor's
