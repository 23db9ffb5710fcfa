"""Abrupt-change detection on the identification window: a windowed GLR test per blade.

A damper that fails at once (``dC -> -1``) or a partial step changes a blade's hinge parameters
between two samples. A sliding-window mean learns the new value only as post-change data fill the
window (``window_s``, 10 s at the defaults) and mixes both states meanwhile. The generalized
likelihood-ratio test of Basseville & Nikiforov (*Detection of Abrupt Changes*, 1993, ch. 7: the
change time is unknown and estimated by maximum likelihood) finds such a change within a second
or two; the identification window of that blade then restarts at the change
(:meth:`grstab.identify.SlidingWindowIdentifier.restart`), so the new state is learnt from
post-change data only.

For every block boundary ``j`` of the window (:class:`grstab.identify.BlockSums`) with at most
``max_post_s`` of data after it and ``min_pre_s`` before it, the blade equations' instrumental-
variable estimates before (``theta_a``, covariance ``P_a``) and after (``theta_b``, ``P_b``) the
boundary are compared::

    g_j = (theta_b - theta_a)^T (P_a + P_b)^-1 (theta_b - theta_a)

which is chi-square with (number of identified parameters) degrees of freedom when nothing
changed (the two estimates are independent: disjoint data). The covariances are the white-error
ones (the post-change segment is too short to estimate its own noise colour); ``g_j`` is divided
by the variance inflation of the data before the boundary
(:func:`grstab.identify.noise_inflation`: 1 for white errors; coloured sensor noise, docs/sensors.md). The boundary with the largest
``g_j`` is the most likely change time; once it has ``min_post_s`` of data after it and ``g_j``
exceeds ``threshold``, the change is detected there (waiting for ``min_post_s`` keeps a change
seen through a few samples from being placed at an earlier boundary). The default threshold (60, about ``10^-12`` per test
for 3 degrees of freedom) keeps the many correlated tests (every report, about 15 boundaries, each
blade) quiet on nominal data; a change must also be at least ``min_change`` (relative) in some
parameter (20 %: a failing damper, not a drift, which the trend estimate follows better over a
whole window), so a restart is never triggered by a statistically detectable but slow change.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .identify import BlockSums, centred, iv_posterior, noise_inflation


@dataclass(frozen=True)
class ChangeDetection:
    """A detected change: ``stamp`` (s) the boundary it happened at (the post-change data start
    there), ``blades`` (0-based) whose statistic exceeded the threshold, ``statistic`` (N,) the
    largest GLR statistic per blade, ``change`` (N, 3) the estimated jump of ``[dK, dC, dchi]``
    per blade (relative), ``stamps`` (N,) each blade's own most likely change time (s)."""

    stamp: float
    blades: tuple[int, ...]
    statistic: np.ndarray
    change: np.ndarray
    stamps: np.ndarray


class ChangeDetector:
    """Windowed GLR test for an abrupt change of each blade's hinge parameters.

    ``threshold``: GLR statistic for a change; ``min_change``: smallest relative jump of any
    parameter that counts; ``min_post_s`` / ``min_pre_s`` (s): data needed after / before a
    candidate boundary; ``max_post_s`` (s): how far back a change is looked for; ``prior_std``:
    prior of the estimates (as the identifier's).
    """

    def __init__(self, threshold: float = 60.0, min_change: float = 0.2, min_post_s: float = 0.5,
                 min_pre_s: float = 2.0, max_post_s: float = 4.0, prior_std: float = 1.0):
        if not threshold > 0.0:
            raise ValueError(f"threshold: must be positive, got {threshold}")
        if not 0.0 < min_post_s <= max_post_s:
            raise ValueError(f"min_post_s: must be in (0, max_post_s], got {min_post_s}")
        self.threshold = float(threshold)
        self.min_change = float(min_change)
        self.min_post_s = float(min_post_s)
        self.min_pre_s = float(min_pre_s)
        self.max_post_s = float(max_post_s)
        self.prior_std = float(prior_std)

    def test(self, blocks: BlockSums) -> ChangeDetection | None:
        """The most likely change in the window, or None when no blade's statistic exceeds the
        threshold."""
        b = blocks.start.size
        if b < 2:
            return None
        newest = float(blocks.end[-1])
        post_s = newest - blocks.start  # data after each boundary j (the start of block j)
        candidates = np.flatnonzero(post_s <= self.max_post_s)
        candidates = candidates[candidates >= 1]
        if candidates.size == 0:
            return None
        live = blocks.live.astype(float)  # (b, N)
        masked = {name: np.einsum("bk,bk...->bk...", live, arr) for name, arr in blocks.sums.items()}
        counts = blocks.count[:, None] * live
        before = {name: np.cumsum(arr, axis=0) for name, arr in masked.items()}  # inclusive
        total = {name: arr[-1] for name, arr in before.items()}
        pre = {name: arr[candidates - 1] for name, arr in before.items()}  # blocks < j
        post = {name: total[name][None] - pre[name] for name in masked}
        count_pre = np.cumsum(counts, axis=0)[candidates - 1]
        count_post = counts.sum(axis=0)[None] - count_pre
        # pre-change data must span min_pre_s within each blade's live window
        first_live = np.where(blocks.live, blocks.start[:, None], np.inf).min(axis=0)  # (N,)
        enough = (blocks.start[candidates][:, None] - first_live[None]) >= self.min_pre_s  # (J, N)
        p = blocks.sums["zy"].shape[-1]
        prior = np.full(p, self.prior_std)
        plain_pre = pre
        pre, _ = centred(pre, count_pre)  # each segment with its own constant (sensor biases)
        post, _ = centred(post, count_post)
        theta_a, cov_a, _ = iv_posterior(pre, count_pre, prior)
        theta_b, cov_b, _ = iv_posterior(post, count_post, prior)
        informative = (np.einsum("...ii->...i", pre["phiphi"]) > 0.0) & (np.einsum("...ii->...i", post["phiphi"]) > 0.0)
        diff = np.where(informative, theta_b - theta_a, 0.0)
        cov = cov_a + cov_b + (~informative)[..., None] * np.eye(p)
        stat = np.einsum("...i,...i->...", diff, np.linalg.solve(cov, diff[..., None])[..., 0])
        relevant = np.max(np.abs(diff), axis=-1) >= self.min_change
        stat = np.where(enough & relevant & (count_post > 0) & (count_pre > 0), stat, 0.0)  # (J, N)
        if not np.any(stat > self.threshold):
            return None  # the white-error statistic is the larger: nothing to find (the usual case, cheap)
        # autocorrelated equation errors make the white-error statistic too large: divided by the
        # variance inflation of the data before each candidate (b, J, N, ...) (a change inside them
        # inflates it, so such a late boundary loses to the change's own)
        before_candidate = (np.arange(b)[:, None] < candidates[None, :]).astype(float)  # (b, J)
        pre_blocks = {name: np.einsum("bj,bk...->bjk...", before_candidate, masked[name]) for name in ("zphi", "zy", "sz")}
        _, pre_blocks = centred(plain_pre, count_pre, pre_blocks)
        stat = stat / noise_inflation(pre, count_pre, prior, pre_blocks)
        best = np.argmax(stat, axis=0)  # (N,)
        n = stat.shape[1]
        largest = stat[best, np.arange(n)]
        # the most likely boundary must have min_post_s of data after it: a change seen through a
        # few samples is not yet located (an earlier boundary, half pre-change data, fits best)
        located = post_s[candidates[best]] >= self.min_post_s
        flagged = np.flatnonzero((largest > self.threshold) & located)
        if flagged.size == 0:
            return None
        worst = flagged[np.argmax(largest[flagged])]
        stamps = blocks.start[candidates[best]]
        return ChangeDetection(stamp=float(stamps[worst]), blades=tuple(int(k) for k in flagged),
                               statistic=largest, change=diff[best, np.arange(n)], stamps=stamps)
