"""Does the blade model fit the data? Model-adequacy tests on every identification window.

The identification (:mod:`grstab.identify`) assumes that each blade's equation holds up to an
equation error that is independent of what drives the blade and correlated over much less than
one of the window's blocks (0.25 s; coloured sensor noise of a few ms). Two tests check it on
each window, at the window's fit (a deviation and its trend per blade), from the sums the window
keeps per block (nothing per sample beyond them):

- **Residual whiteness** (after the noise model): the blocks' instrument scores ``g_b = sum z e``
  must be uncorrelated from block to block (the noise model's assumption, the basis of the
  batch-means covariance; the constant model's scores, p of them). Multivariate portmanteau (Hosking 1980) over lags 1..``WHITENESS_LAGS``
  of the scores whitened by their covariance: ``Q = B sum_l tr(C_l^T C_0^-1 C_l C_0^-1)``,
  chi-square with ``p^2 L`` degrees of freedom (p: the blade's informative parameters).
  A model error leaves motion in the residual, whose slow envelope correlates neighbouring blocks.
- **Input-residual correlation**: the residual must not correlate with the inputs that drive the
  blade (the hub accelerations' moments and the speed change's, ``INPUT_LAG_S`` earlier, past the
  sensor noise's own correlation). Hotelling's T^2 of the blocks' ``sum u e``, F-distributed with
  ``(k, B - k)`` degrees of freedom. A hub channel of the wrong sign or delay, a wrong inertia or
  gain leave part of the input in the residual.

Each p-value is compared with ``ALPHA`` (per blade and test, per window); a window fails when any
blade's p-value is below it. The monitor tests once per block (``grstab.pipeline``); the
measured false-alarm rate is in docs/model.md ("When the model does not fit").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

ALPHA = 1e-6  # per blade, test and window
WHITENESS_LAGS = 2
MIN_BLOCKS = 12  # fewer blocks (after a start or restart): not tested
MIN_RELATIVE_RESIDUAL = 1e-6  # residual rms / stiffness-moment rms below which the data are exact


@dataclass(frozen=True)
class ModelFit:
    """The tests' p-values per blade (``nan``: not tested) and the level they are judged at."""

    whiteness_p: np.ndarray
    input_p: np.ndarray
    alpha: float = ALPHA

    @property
    def failing(self) -> list[str]:
        """What fails, one phrase per test and blade (empty: the model fits)."""
        out = []
        for name, values in (("residuals not white", self.whiteness_p),
                             ("residuals correlate with the hub/speed inputs", self.input_p)):
            for k in np.flatnonzero(np.nan_to_num(values, nan=1.0) < self.alpha):
                out.append(f"{name} on blade {k + 1} (p = {values[k]:.1e})")
        return out

    @property
    def status(self) -> str:
        """``"ok"`` or ``"misfit: <failing tests>"`` (the stability status' ``model_fit`` value)."""
        failing = self.failing
        return "misfit: " + "; ".join(failing) if failing else "ok"


def check(scores, cross, live, relative_residual, alpha: float = ALPHA) -> ModelFit:
    """The two tests on a window's blocks: ``scores`` (b, N, P) instrument scores, ``cross``
    (b, N, K) input-residual sums, ``live`` (b, N), ``relative_residual`` (N,) (see
    :meth:`grstab.identify.SlidingWindowIdentifier.residual_blocks`). A blade with fewer than
    ``MIN_BLOCKS`` blocks, or whose residual is below ``MIN_RELATIVE_RESIDUAL`` of its stiffness
    moment (data exact to the integrator's accuracy: any error is significant, none matters), is
    not tested."""
    n = live.shape[1]
    white, inputs = np.full(n, math.nan), np.full(n, math.nan)
    for k in range(n):
        used = live[:, k]
        if used.sum() < MIN_BLOCKS or relative_residual[k] < MIN_RELATIVE_RESIDUAL:
            continue
        white[k] = whiteness_p(scores[used, k])
        inputs[k] = input_correlation_p(cross[used, k])
    return ModelFit(white, inputs, alpha)


def _columns(x) -> np.ndarray:
    """The columns of ``x`` (b, P) that hold anything (a parameter or input without signal: none)."""
    scale = np.abs(x).max(axis=0)
    return x[:, scale > 1e-12 * max(float(scale.max(initial=0.0)), 1e-300)]


def whiteness_p(scores) -> float:
    """p-value of the multivariate portmanteau test of no correlation at lags 1..WHITENESS_LAGS
    between consecutive blocks' scores (b, P); nan when there is nothing to test."""
    x = _columns(scores)
    b, p = x.shape
    if p == 0 or b <= WHITENESS_LAGS + p:
        return math.nan
    c0_inv = np.linalg.pinv(x.T @ x / b)
    q = 0.0
    for lag in range(1, WHITENESS_LAGS + 1):
        c = x[lag:].T @ x[:-lag] / b
        q += b * float(np.trace(c.T @ c0_inv @ c @ c0_inv))
    return float(special.chdtrc(p * p * WHITENESS_LAGS, q))  # chi-square survival function


def input_correlation_p(cross) -> float:
    """p-value of Hotelling's test that the blocks' input-residual sums (b, K) have mean zero;
    nan when there is nothing to test."""
    x = _columns(cross)
    b, k = x.shape
    if k == 0 or b <= k + 1:
        return math.nan
    mean = x.mean(axis=0)
    cov = np.cov(x, rowvar=False).reshape(k, k)
    t2 = b * float(mean @ np.linalg.pinv(cov) @ mean)
    f = t2 * (b - k) / (k * (b - 1))
    return float(special.fdtrc(k, b - k, f))  # F survival function
