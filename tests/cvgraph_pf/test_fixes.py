import numpy as np
import pytest

import cvgraph_pf as pf
from cvgraph_pf import CvgraphError, cluster_fixes, mean_shift
from cvgraph_pf.fixes import _sklearn_mean_shift


def test_largest_cluster_wins_over_outliers_ranked_first():
    rng = np.random.default_rng(0)
    inliers = rng.normal([100.0, 200.0], 3.0, (15, 2))
    outliers = np.array([[900, 50], [400, 700], [20, 20], [600, 600], [1000, 1000.0]])
    xy = np.vstack([outliers, inliers])  # the outliers are the best-ranked retrievals
    ids = np.arange(100, 120)
    fixes = cluster_fixes(xy, bandwidth=20.0, indices=ids)
    best = fixes[0]
    assert best.support == 15
    np.testing.assert_allclose(best.mean, inliers.mean(axis=0))
    np.testing.assert_allclose(best.cov, np.cov(inliers.T))
    assert best.members.tolist() == list(range(105, 120))
    assert best.k == 20
    assert [f.support for f in fixes] == [15, 1, 1, 1, 1, 1]


def test_equal_clusters_are_ranked_by_best_retrieval():
    xy = np.array([[0, 0], [500, 0], [1, 0], [501, 0.0]])
    fixes = cluster_fixes(xy, bandwidth=5.0)
    assert [f.support for f in fixes] == [2, 2]
    assert fixes[0].members.tolist() == [0, 2]
    np.testing.assert_allclose(fixes[0].mean, [0.5, 0.0])


def test_single_retrieval_has_zero_spread():
    (fix,) = cluster_fixes(np.array([[3.0, 4.0]]), bandwidth=10.0)
    assert fix.support == 1
    np.testing.assert_array_equal(fix.cov, np.zeros((2, 2)))
    np.testing.assert_array_equal(fix.mean, [3.0, 4.0])


def test_numpy_mean_shift_matches_scikit_learn():
    rng = np.random.default_rng(7)
    for _ in range(60):
        n_in, n_out = int(rng.integers(1, 30)), int(rng.integers(0, 10))
        xy = np.vstack(
            [
                rng.normal(rng.uniform(0, 300, 2), rng.uniform(1, 15), (n_in, 2)),
                rng.uniform(0, 300, (n_out, 2)),
            ]
        )
        bw = float(rng.uniform(3, 40))
        centers, labels = mean_shift(xy, bw)
        ref_centers, ref_labels = _sklearn_mean_shift(xy, bw)
        np.testing.assert_allclose(centers, ref_centers, atol=1e-8)
        np.testing.assert_array_equal(labels, ref_labels)
        ours = cluster_fixes(xy, bw)[0]
        theirs = cluster_fixes(xy, bw, backend="sklearn")[0]
        np.testing.assert_allclose(ours.mean, theirs.mean)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"xy": np.zeros((0, 2)), "bandwidth": 1.0}, "k≥1"),
        ({"xy": np.zeros((3, 3)), "bandwidth": 1.0}, "shape"),
        ({"xy": np.array([[0.0, np.nan]]), "bandwidth": 1.0}, "non-finite"),
        ({"xy": np.zeros((2, 2)), "bandwidth": 0.0}, "bandwidth"),
        ({"xy": np.zeros((2, 2)), "bandwidth": 1.0, "backend": "cuda"}, "backend"),
    ],
)
def test_bad_input_is_named(kwargs, message):
    with pytest.raises(CvgraphError, match=message):
        cluster_fixes(**kwargs)


def test_fixes_of_a_map_smaller_than_k_use_the_whole_map(small_map):
    ev = pf.DescriptorEvidence(small_map, np.array([1.0, 0.0, 0.0, 0.0], np.float32))
    whole = ev.fixes(4, 20.0)
    assert ev.fixes(20, 20.0) == whole
    assert sorted(i for f in whole for i in f.members) == [0, 1, 2, 3]


def test_the_clusters_covariance_is_numpys_to_the_bit():
    from cvgraph_pf.fixes import _sample_cov

    rng = np.random.default_rng(9)
    for n in (4, 5, 7, 20, 41):
        pts = rng.normal(0, 30, (n, 2)) + rng.uniform(-5e3, 5e3, 2)
        np.testing.assert_array_equal(_sample_cov(pts), np.cov(pts.T))
        np.testing.assert_array_equal(_sample_cov(pts[::2]), np.cov(pts[::2].T))
