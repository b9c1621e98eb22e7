import numpy as np
import pytest

from cvgraph.descriptors.recall import ranks_of_true_pairs, recall_at, recall_curve
from cvgraph.evidence.index import AerialIndex
from cvgraph.evidence.steps import DriveEvidence
from cvgraph_pf import AerialMap, DescriptorEvidence


def test_recall_counts_strictly_closer_images_as_the_paper_defines():
    # Query i's true pair is database row i. Distances on a line make ranks clear.
    db = np.array([[0.0], [1.0], [2.0], [3.0], [4.0]])
    q = np.array([[0.0], [1.4], [2.5], [0.0], [4.0]])
    ranks = ranks_of_true_pairs(q, db, np.arange(5))
    # q2 = 2.5 is as far from row 3 as from its pair, row 2: a tie is not closer.
    # q3 = 0.0: rows 0, 1 and 2 are closer than its pair, row 3.
    assert ranks.tolist() == [0, 0, 0, 3, 0]
    # N = 5: top-p % lets ⌊p·N⌋ images be closer: 0 at 1 %, 2 at 40 %, 3 at 60 %.
    assert recall_at(ranks, 5, 1.0) == pytest.approx(0.8)
    assert recall_at(ranks, 5, 40.0) == pytest.approx(0.8)
    assert recall_at(ranks, 5, 60.0) == pytest.approx(1.0)
    _, curve = recall_curve(ranks, 5)
    assert (np.diff(curve) >= 0).all() and curve[-1] == 1.0


def test_a_large_database_is_ranked_a_block_at_a_time_to_the_same_ranks():
    rng = np.random.default_rng(1)
    db = rng.normal(size=(3000, 16)).astype(np.float16)  # as a large map is kept
    pair = rng.integers(0, len(db), 1500)
    q = db[pair].astype(np.float32) + rng.normal(0, 1.0, (1500, 16))
    q[:3] = db[pair[:3]]  # exact matches: the pair itself never counts
    # Plain differences, query by query, as the reference.
    ref = db.astype(np.float64)
    whole = np.array(
        [
            int((d < d[p] - 1e-9).sum())
            for d, p in (
                (((ref - x.astype(np.float64)) ** 2).sum(1), p)
                for x, p in zip(q, pair, strict=True)
            )
        ]
    )
    mapped = np.lib.stride_tricks.as_strided(db)  # a view, not converted whole
    blocks = ranks_of_true_pairs(q, mapped, pair, rows=700, block=256)
    np.testing.assert_array_equal(blocks, whole)
    np.testing.assert_array_equal(ranks_of_true_pairs(q, db, pair), whole)
    assert whole[:3].tolist() == [0, 0, 0] and whole.max() > 700  # many blocks


def test_top_1_percent_of_a_hundred_allows_one_closer_image():
    ranks = np.array([0, 1, 2, 5])
    assert recall_at(ranks, 100, 1.0) == pytest.approx(0.5)  # ⌊1⌋ + 1 = 2 → ranks 0, 1


@pytest.mark.parametrize("kind", ["flat-l2", "flat-ip"])
def test_exact_faiss_search_equals_brute_force(kind):
    rng = np.random.default_rng(0)
    db = rng.normal(size=(500, 32)).astype(np.float32)
    db /= np.linalg.norm(db, axis=1, keepdims=True)
    q = db[:40] + rng.normal(0, 0.2, (40, 32)).astype(np.float32)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    idx, dist = AerialIndex(db, kind).search(q, 10)
    d = np.linalg.norm(q[:, None] - db[None], axis=2)
    np.testing.assert_array_equal(idx, np.argsort(d, axis=1)[:, :10])
    np.testing.assert_allclose(dist, np.sort(d, axis=1)[:, :10], atol=1e-4)


@pytest.mark.parametrize(
    "kind, dtype",
    [("hnsw", np.float32), ("ivf-sq8", np.float16), ("hnsw-sq8", np.float16)],
)
def test_approximate_indexes_find_most_true_neighbours(kind, dtype):
    rng = np.random.default_rng(1)
    db = rng.normal(size=(3000, 32)).astype(dtype)
    q = rng.normal(size=(100, 32)).astype(np.float32)
    exact, _ = AerialIndex(db).search(q, 10)
    approx, _ = AerialIndex(db, kind, nlist=30, nprobe=20).search(q, 10)
    overlap = np.mean(
        [len(set(a) & set(b)) / 10 for a, b in zip(exact, approx, strict=True)]
    )
    assert overlap > 0.9


def test_drive_evidence_is_shared_and_agrees_with_the_filters_own():
    rng = np.random.default_rng(2)
    desc = rng.normal(size=(300, 16)).astype(np.float32)
    amap = AerialMap(rng.uniform(0, 500, (300, 2)), desc)
    queries = desc[:20] + rng.normal(0, 0.3, (20, 16)).astype(np.float32)
    queries[5] = np.nan
    ev = DriveEvidence(amap, queries, k_max=30)
    assert ev[3] is ev[3]  # one object per step, memoised
    ref = DescriptorEvidence(amap, queries[3])
    np.testing.assert_array_equal(ev[3].top_k(20)[0], ref.top_k(20)[0])
    np.testing.assert_allclose(ev[3].top_k(20)[1], ref.top_k(20)[1], atol=1e-4)
    np.testing.assert_array_equal(ev[3].top_k(40)[0], ref.top_k(40)[0])  # past k_max
    assert ev[3].fixes(20, 20.0)[0].support == ref.fixes(20, 20.0)[0].support
    assert not ev[5].valid


@pytest.mark.parametrize("kind", ["ivf-sq8", "hnsw-sq8"])
def test_an_approximate_index_is_kept_on_disk_and_read_back(tmp_path, kind):
    rng = np.random.default_rng(3)
    desc = rng.normal(size=(2000, 16)).astype(np.float32)
    amap = AerialMap(rng.uniform(0, 500, (2000, 2)), desc)
    queries = desc[:30] + rng.normal(0, 0.2, (30, 16)).astype(np.float32)
    path = tmp_path / "idx" / f"{kind}.faiss"
    first = DriveEvidence(amap, queries, 10, kind, index_cache=path)
    assert path.is_file()
    again = DriveEvidence(amap, queries, 10, kind, index_cache=path)
    np.testing.assert_array_equal(first.top_idx, again.top_idx)
    np.testing.assert_array_equal(first.top_dist, again.top_dist)
    path.write_bytes(b"not an index")  # unreadable: rebuilt and rewritten
    rebuilt = DriveEvidence(amap, queries, 10, kind, index_cache=path)
    np.testing.assert_array_equal(first.top_idx, rebuilt.top_idx)
    assert path.stat().st_size > 1000
