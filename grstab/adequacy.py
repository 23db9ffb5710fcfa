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
    tested = [k for k in range(n) if live[:, k].sum() >= MIN_BLOCKS and relative_residual[k] >= MIN_RELATIVE_RESIDUAL]
    for statistic, values, out in ((whiteness_p, scores, white), (input_correlation_p, cross, inputs)):
        # blades with the same blocks and the same columns holding anything are tested in one
        # batched computation (usually all of them)
        groups = {}
        for k in tested:
            used = live[:, k]
            groups.setdefault((used.tobytes(), _signal_columns(values[used, k]).tobytes()), []).append(k)
        for blades in groups.values():
            used = live[:, blades[0]]
            columns = _signal_columns(values[used, blades[0]])
            out[blades] = statistic(np.swapaxes(values[used][:, blades][..., columns], 0, 1))
    return ModelFit(white, inputs, alpha)


def _signal_columns(x) -> np.ndarray:
    """Which columns of ``x`` (b, P) hold anything (a parameter or input without signal: none)."""
    scale = np.abs(x).max(axis=0)
    return scale > 1e-12 * max(float(scale.max(initial=0.0)), 1e-300)


def whiteness_p(scores) -> np.ndarray:
    """p-values (...) of the multivariate portmanteau test of no correlation at lags
    1..WHITENESS_LAGS between consecutive blocks' scores (..., b, P), every column holding
    signal; nan when there is nothing to test."""
    x = np.asarray(scores, dtype=float)
    b, p = x.shape[-2:]
    if p == 0 or b <= WHITENESS_LAGS + p:
        return np.full(x.shape[:-2], math.nan)
    xt = np.swapaxes(x, -1, -2)
    c0_inv = np.linalg.pinv(xt @ x / b)
    q = 0.0
    for lag in range(1, WHITENESS_LAGS + 1):
        c = xt[..., lag:] @ x[..., :-lag, :] / b
        q = q + b * np.trace(np.swapaxes(c, -1, -2) @ c0_inv @ c @ c0_inv, axis1=-2, axis2=-1)
    return special.chdtrc(p * p * WHITENESS_LAGS, q)  # chi-square survival function


def input_correlation_p(cross) -> np.ndarray:
    """p-values (...) of Hotelling's test that the blocks' input-residual sums (..., b, K), every
    column holding signal, have mean zero; nan when there is nothing to test."""
    x = np.asarray(cross, dtype=float)
    b, k = x.shape[-2:]
    if k == 0 or b <= k + 1:
        return np.full(x.shape[:-2], math.nan)
    mean = x.mean(axis=-2)
    deviation = x - mean[..., None, :]
    cov = np.swapaxes(deviation, -1, -2) @ deviation / (b - 1)
    t2 = b * (mean[..., None, :] @ np.linalg.pinv(cov) @ mean[..., None])[..., 0, 0]
    f = t2 * (b - k) / (k * (b - 1))
    return special.fdtrc(k, b - k, f)  # F survival function
