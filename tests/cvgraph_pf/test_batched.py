"""Runs stepped together give every run exactly its lone filter's beliefs."""

import numpy as np
import pytest

import cvgraph_pf as pf
from cvgraph_pf.toy import toy_world


def _lone_and_batched(
    model, steps=120, runs=4, nan_at=(30,), none_at=(50,), resampler="sus"
):
    world = toy_world(n_steps=steps, dim=32, query_noise=0.4, seed=5)
    rng = np.random.default_rng(9)
    motions = [world.odometry(1.0, rng) for _ in range(runs)]
    priors = [world.prior(4.0, rng) for _ in range(runs)]

    # One evidence object per step, shared by the runs, as in cvgraph compare:
    # a step's distances are then computed once, whichever run asks first.
    shared = [
        None
        if t in none_at
        else pf.DescriptorEvidence(
            world.aerial_map,
            np.full(world.aerial_map.dim, np.nan, np.float32)
            if t in nan_at
            else world.queries[t],
        )
        for t in range(steps)
    ]

    def query(t):
        return shared[t]

    def filt(r):
        return pf.ParticleFilter(
            world.aerial_map, model, 150, rng=10 + r, resampler=resampler
        )

    lone = []
    for r in range(runs):
        f = filt(r)
        out = [f.start(priors[r]), f.step(None, query(0))]
        out += [f.step(motions[r][t - 1], query(t)) for t in range(1, steps)]
        lone.append(out)
    batch = pf.BatchedFilters([filt(r) for r in range(runs)])
    got = [[b] for b in batch.start(priors)]
    for t in range(steps):
        step = batch.step(
            [None if t == 0 else motions[r][t - 1] for r in range(runs)], query(t)
        )
        for r, b in enumerate(step):
            got[r].append(b)
    return lone, got, batch


@pytest.mark.parametrize(
    ("model", "resampler"),
    [
        (pf.CAPF(), "sus"),
        (pf.PPF(), "sus"),
        (pf.RobustFix(), "sus"),
        (pf.MixtureFix(), "sus"),
        (pf.CAPF(), "stratified"),  # resampled run by run
    ],
    ids=repr,
)
def test_every_run_equals_its_lone_filter_bit_for_bit(model, resampler):
    lone, got, batch = _lone_and_batched(model, resampler=resampler)
    for a, b in zip(lone, got, strict=True):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x.mean, y.mean)
            np.testing.assert_array_equal(x.cov, y.cov)
            assert (x.degenerate, x.reason) == (y.degenerate, y.reason)
            assert x.ess == y.ess or (np.isnan(x.ess) and np.isnan(y.ess))
    assert got[0][31].degenerate and "not finite" in got[0][31].reason
    assert [f.degenerate_steps for f in batch.filters] == [1] * 4


def test_runs_must_share_map_model_and_resampling():
    world = toy_world(n_steps=5, dim=8, seed=0)
    a = pf.ParticleFilter(world.aerial_map, pf.CAPF(), 50, rng=0)
    with pytest.raises(pf.CvgraphError, match="must share"):
        pf.BatchedFilters([a, pf.ParticleFilter(world.aerial_map, pf.PPF(), 50, rng=1)])
    with pytest.raises(pf.CvgraphError, match="must share"):
        pf.BatchedFilters(
            [
                a,
                pf.ParticleFilter(
                    world.aerial_map, pf.CAPF(), 50, resample_below_ess=0.5
                ),
            ]
        )


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize(
    ("n_images", "n_asked", "known_before"),
    [
        (40, 300, True),  # rows asked earlier in the step: the merge by sort
        (40, 300, False),  # a fresh step over a short span: the table
        (50_000, 4, False),  # a fresh step over a wide span: the sort again
    ],
)
def test_distances_in_turn_are_the_distances_each_asker_would_get(
    n_images, n_asked, known_before, compiled, monkeypatch
):
    """Row by row what each asker gets alone; the fresh step's table by the
    compiled bookkeeping and by numpy's alike."""
    from cvgraph_pf import evidence

    rng = np.random.default_rng(4)
    amap = pf.AerialMap(
        rng.uniform(0, 1000, (n_images, 2)),
        rng.normal(size=(n_images, 64)).astype(np.float32),
    )
    query = rng.normal(size=64).astype(np.float32)
    asks = rng.integers(0, n_images, size=(5, n_asked))
    asks[3] = asks[1]  # an asker with nothing new
    one = pf.DescriptorEvidence(amap, query)
    many = pf.DescriptorEvidence(amap, query)
    if known_before:
        for ev in (one, many):
            ev.distances(asks[0, :40])
    want = np.stack([one.distances(a) for a in asks])
    if not compiled:
        monkeypatch.setattr(evidence, "compiled", lambda kernel: None)
    got = many.distances_in_turn(asks)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(many._rows, one._rows)
    np.testing.assert_array_equal(many._vals, one._vals)


def test_a_distance_is_the_same_whoever_asks_for_it_first():
    """Rows asked in different company (alone, in blocks, all at once) get
    the same distance to the last bit: methods sharing a step's evidence
    cannot change each other's numbers."""
    rng = np.random.default_rng(11)
    amap = pf.AerialMap(
        rng.uniform(0, 1000, (3000, 2)),
        rng.normal(size=(3000, 256)).astype(np.float32),
    )
    query = rng.normal(size=256).astype(np.float32)
    everything = pf.DescriptorEvidence(amap, query).all_distances()
    for _ in range(40):
        ev = pf.DescriptorEvidence(amap, query)
        for _ in range(3):
            start = int(rng.integers(0, 2900))
            rows = start + rng.integers(0, 100, size=int(rng.integers(1, 60)))
            np.testing.assert_array_equal(ev.distances(rows), everything[rows])
        scattered = rng.choice(3000, size=50, replace=False)
        np.testing.assert_array_equal(ev.distances(scattered), everything[scattered])
