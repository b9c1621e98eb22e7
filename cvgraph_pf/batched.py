"""Several runs of one particle filter stepped together.

The R runs of a comparison differ only in their odometry noise, their start
and their own random numbers; their evidence is the same. ``BatchedFilters``
holds the particles of every run in one ``(R, M, 2)`` array and steps them in
lockstep: the prediction, the weight normalisation and the estimate are one
vectorised pass, while each run draws from its own generator exactly what it
would draw alone, and asks each step's evidence object — one per step,
shared by the runs, as ``cvgraph compare`` shares them — in the order the
lone runs would (run 0 first), so every run's beliefs equal its lone
filter's, bit for bit (tested). A run whose step cannot use the evidence
takes its lone filter's fallback (the very checks of
``ParticleFilter._weighed``). The likelihood weighs every run's particles in
one call where the model's values are per particle (``per_particle``:
PPF without a gate, the fix models), and CAPF finds every run's nearest
tiles at once (``CAPF.log_likelihoods``); any other model is asked once per
run.
"""

from __future__ import annotations

import numpy as np

from .errors import CvgraphError
from .evidence import as_evidence
from .filter import ParticleFilter
from .likelihoods import Update
from .resampling import ess_rows, sus, sus_rows
from .state import Belief, Gaussian, Motion


class BatchedFilters:
    """``filters``: R ``ParticleFilter`` of one aerial map, likelihood, particle
    count and resampler, resampling every step (the paper's), each with its
    own generator. ``start(priors)`` and ``step(motions, q)`` take one prior /
    motion per run and return one ``Belief`` per run."""

    def __init__(self, filters: list[ParticleFilter]) -> None:
        if not filters:
            raise CvgraphError("BatchedFilters: no filters")
        first = filters[0]
        for f in filters:
            if not isinstance(f, ParticleFilter):
                raise CvgraphError("BatchedFilters: every run must be a ParticleFilter")
            same = (
                f.aerial_map is first.aerial_map
                and type(f.likelihood) is type(first.likelihood)
                and repr(f.likelihood) == repr(first.likelihood)
                and f.n_particles == first.n_particles
                and f.resampler_name == first.resampler_name
            )
            if not same or f.resample_below_ess is not None:
                raise CvgraphError(
                    "BatchedFilters: runs must share the map, the likelihood, the "
                    "particle count and the resampler, and resample every step"
                )
        self.filters = filters
        self._sus = first._resample is sus  # systematic is the same scheme
        self._row_starts = (np.arange(len(filters)) * first.n_particles)[:, None]

    def __len__(self) -> int:
        return len(self.filters)

    def start(self, priors: list[Gaussian]) -> list[Belief]:
        beliefs = [f.start(p) for f, p in zip(self.filters, priors, strict=True)]
        self._particles = np.stack([f._particles for f in self.filters])
        self._log_w = np.stack([f._log_w for f in self.filters])
        self._share_state()
        # Each particle as x + iy, a view of the same memory: adding a run's
        # offset to all its particles is then one contiguous pass (the very
        # additions of x and y, one by one).
        self._xy = self._particles.view(np.complex128)[..., 0]
        m = self.filters[0].n_particles
        # The weights after resampling, as the lone filter's estimate takes them.
        self._equal_w = np.exp(np.full(self._log_w.shape, -np.log(m)))
        return beliefs

    def _share_state(self) -> None:
        """Each filter's particles and log-weights become views of the batch's
        rows, so whatever either side writes the other sees."""
        for r, f in enumerate(self.filters):
            f._particles, f._log_w = self._particles[r], self._log_w[r]

    def step(self, motions: list[Motion | None], q: object) -> list[Belief]:
        """One step of every run: predict, update, resample, estimate."""
        filters, p = self.filters, self._particles
        m = filters[0].n_particles
        moving = [r for r, mo in enumerate(motions) if mo is not None]
        if moving:
            z = np.empty((len(moving), m, 2))
            for i, r in enumerate(moving):  # each run's own draws, as alone
                filters[r].rng.standard_normal(out=z[i])
            chol = motions[moving[0]].chol
            if all(motions[r].chol is chol for r in moving):  # one noise model
                noise = np.matmul(z, chol.T)
            else:
                noise = np.matmul(z, np.array([motions[r].chol.T for r in moving]))
            delta = np.array([motions[r].delta for r in moving])
            if len(moving) == len(filters):
                self._xy += delta.view(np.complex128)
                p += noise
            else:
                p[moving] += delta[:, None, :]
                p[moving] += noise
        evidence = as_evidence(filters[0].aerial_map, q)
        log_w, top, rows, fixes = self._weigh(evidence)
        if rows:  # the lone filter's normalisation, every run at once
            w = np.exp(log_w - top[:, None])
            total = w.sum(axis=1)
            log_w -= (top + np.log(total))[:, None]
            for r, fix, e in zip(rows, fixes, ess_rows(w, total), strict=True):
                filters[r]._set_info(fix, None, False, e)
        if len(rows) < len(filters):  # some runs kept their weights
            if rows:
                self._log_w[rows] = log_w
            log_w = self._log_w
        weights = np.exp(log_w)
        if self._sus:
            idx = sus_rows(weights, [f.rng for f in filters])
            idx += self._row_starts  # ancestors as rows of all runs' particles
            p[:] = p.reshape(-1, 2).take(idx.reshape(-1), axis=0).reshape(p.shape)
        else:
            for r, f in enumerate(filters):
                idx = f._resample(weights[r], f.rng, validate=False)
                p[r] = p[r][idx]
        self._log_w[:] = -np.log(m)
        return self._estimates()

    def _weigh(self, evidence) -> tuple:
        """The unnormalised log-weights ``(len(rows), M)`` of the runs ``rows``
        whose update can be used, their maxima and their fixes; every other
        run takes its lone filter's fallback (``ParticleFilter._weighed``'s
        very checks)."""
        filters = self.filters
        ll, updates = self._updates(evidence)
        if ll is None and all(u is not None and u.log_w is not None for u in updates):
            ll = np.array([u.log_w for u in updates], dtype=np.float64)
        if ll is not None and ll.shape == self._log_w.shape:
            log_w = self._log_w + ll
            # A NaN or +inf anywhere makes its run's maximum NaN or +inf:
            # finite maxima are the lone checks all passed.
            top = log_w.max(axis=1)
            if np.isfinite(top).all():  # the common step
                if updates is None:
                    fixes = [None] * len(filters)
                else:
                    fixes = [u.fix for u in updates]
                return log_w, top, list(range(len(filters))), fixes
        if updates is None:
            updates = [Update(row) for row in ll]
        weighed, rows, fixes = [], [], []
        for r, upd in enumerate(updates):  # in run order
            f = filters[r]
            if upd is None:
                f._without_evidence(evidence)
                continue
            log_w = f._weighed(upd)  # None: the run took its fallback
            if log_w is not None:
                weighed.append(log_w)
                rows.append(r)
                fixes.append(upd.fix)
        if not weighed:
            return None, None, rows, fixes
        log_w = np.stack(weighed)
        return log_w, log_w.max(axis=1), rows, fixes

    def _updates(self, evidence) -> tuple[np.ndarray | None, list | None]:
        """Every run's log-likelihoods as one array ``(R, M)`` where the model
        gives them in one call (then no updates), else each run's update
        (None: no usable evidence this step)."""
        if evidence is None or not evidence.valid:
            return None, [None] * len(self.filters)
        f, p = self.filters[0], self._particles
        model, amap = f.likelihood, f.aerial_map
        if callable(getattr(model, "log_likelihoods", None)):
            ll = model.log_likelihoods(p, evidence, amap)
            if ll is not None:
                return ll, None
        elif getattr(model, "per_particle", False):
            r, m = p.shape[:2]
            upd = model.log_likelihood(p.reshape(r * m, 2), evidence, amap)
            if upd.log_w is None:
                return None, [upd] * r
            ll = np.asarray(upd.log_w, dtype=np.float64).reshape(r, m)
            return None, [Update(ll[i], upd.fix, upd.reason) for i in range(r)]
        return None, [model.log_likelihood(x, evidence, amap) for x in p]

    def _estimates(self) -> list[Belief]:
        """Every run's belief from its resampled particles (equal weights)."""
        w, p = self._equal_w, self._particles
        mean = np.matmul(w[:, None, :], p)[:, 0]
        d = (self._xy - mean.view(np.complex128)).view(np.float64).reshape(p.shape)
        cov = np.matmul((d * w[:, :, None]).transpose(0, 2, 1), d)
        return [
            Belief.of_arrays(mean[r], cov[r], f._fix, f._degenerate, f._reason, f._ess)
            for r, f in enumerate(self.filters)
        ]
