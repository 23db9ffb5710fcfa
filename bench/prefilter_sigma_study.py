"""Why the lag-angle prefilter's reported sigma is conservative, and whether a Newey-West
(HAC) sandwich covariance from the identification window's own blocks would calibrate it.

    . ros2_ws/env.sh && python bench/prefilter_sigma_study.py [--seeds 16] [--preset minimal]

Per seed, the monitor's identifier is fed the prefiltered input of nominal sanches2013 (as in
``bench/identification.py``); from its blocks (:meth:`SlidingWindowIdentifier.block_sums`) the
window's constant-model 2SLS estimate is formed (:func:`grstab.identify.iv_posterior`), and its
white-error variance is compared with

- the spread of that estimate over the seeds (the factor a calibrated sigma needs: ``needed``), and
- the sandwich ``H^-1 W V W^T H^-1`` (``W = A^T S^-1``, ``H = W A``), ``V`` the long-run covariance
  of the block scores ``sum z e = zy - zphi theta``, with Bartlett weights (Newey & West 1987)
  or flat weights over 1 to 4 s of block lags.

Prints per lag span the mean factor, its relative spread over seeds and blades, and the coverage
of the 1-sigma interval it would give (target 68 %). Then the factor from the design alone, as
the monitor computes it (:func:`grstab.estimate.prefilter_variance_factor`: the prefiltered
equation error's spectrum and the regressors' from the model, the prefilter, the fusion weights
and each run's own noise estimates). A study, not part of ``make bench``.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from grstab.identify import N_PARAMETERS, iv_posterior  # noqa: E402
from grstab.presets import preset  # noqa: E402
from identification import CONFIG, DT, simulate_identifiers  # noqa: E402

LAG_SPANS_S = (1.0, 2.0, 3.0, 4.0)


def window_estimate(blocks):
    """Constant-model estimate, white-error std and variance factors of one window (blades (N,))."""
    live = blocks.live[..., None, None]
    sums = {name: (arr * (live if arr.ndim == 4 else live[..., 0] if arr.ndim == 3 else blocks.live)).sum(axis=0)
            for name, arr in blocks.sums.items()}
    counts = (blocks.count[:, None] * blocks.live).sum(axis=0)
    theta, cov, noise_var = iv_posterior(sums, counts, np.full(N_PARAMETERS, CONFIG.id_prior_std))
    informative = np.einsum("kii->ki", sums["phiphi"]) > 0.0
    zz = sums["zz"] + (~informative)[..., None] * np.eye(N_PARAMETERS)
    weight = np.swapaxes(np.linalg.solve(zz, sums["zphi"]), -1, -2)
    normal_inv = np.linalg.pinv(weight @ sums["zphi"], hermitian=True)
    white = noise_var[:, None, None] * normal_inv
    scores = (blocks.sums["zy"] - np.einsum("bkij,kj->bki", blocks.sums["zphi"], theta)) * blocks.live[..., None]
    block_s = float(np.median(np.diff(blocks.start)))
    factors = {}
    for span in LAG_SPANS_S:
        lags = int(round(span / block_s))
        for kernel in ("bartlett", "flat"):
            long_run = np.einsum("bki,bkj->kij", scores, scores)
            for lag in range(1, lags + 1):
                gamma = np.einsum("bki,bkj->kij", scores[lag:], scores[:-lag])
                w = 1.0 - lag / (lags + 1.0) if kernel == "bartlett" else 1.0
                long_run += w * (gamma + np.swapaxes(gamma, 1, 2))
            sandwich = normal_inv @ weight @ long_run @ np.swapaxes(weight, 1, 2) @ normal_inv
            factors[(span, kernel)] = np.einsum("kii->ki", sandwich)[:, :2] / np.einsum("kii->ki", white)[:, :2]
    return theta[:, :2], np.sqrt(np.einsum("kii->ki", white))[:, :2], factors


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=16)
    parser.add_argument("--preset", default="minimal")
    args = parser.parse_args(argv)
    rotor = preset("sanches2013")
    runs, factors = [], []
    for seed in range(args.seeds):
        identifiers, reconstructions, _ = simulate_identifiers(rotor, args.preset, seed, 10.0, ("lag_angle",))
        runs.append(window_estimate(identifiers["lag_angle"].block_sums()))
        factors.append(reconstructions["lag_angle"].variance_factor())
    theta = np.array([r[0] for r in runs])  # (seeds, N, 2): truth 0
    white = np.array([r[1] for r in runs])
    spread = np.sqrt(np.var(theta, axis=0, ddof=1).mean(axis=0))
    white_rms = np.sqrt((white**2).mean(axis=(0, 1)))
    print(machine_info())
    print(f"{args.preset}, {args.seeds} seeds, window mean of nominal sanches2013; columns dK, dC")
    print(f"spread over seeds {spread}, white-error sigma {white_rms}, needed variance factor {(spread / white_rms) ** 2}")
    print("| lag span s | weights | mean factor dK, dC | relative spread | coverage of 1 sigma dK, dC |")
    print("|---|---|---|---|---|")
    for key in runs[0][2]:
        factor = np.array([r[2][key] for r in runs])
        sigma = white * np.sqrt(np.maximum(factor, 0.0))
        coverage = (np.abs(theta) <= sigma).mean(axis=(0, 1))
        mean = factor.mean(axis=(0, 1))
        print(f"| {key[0]:g} | {key[1]} | {mean.round(3).tolist()} | {(factor.std(axis=(0, 1)) / mean).round(2).tolist()} "
              f"| {(100 * coverage).round(0).tolist()} % |")
    # the monitor's factor (grstab.estimate.prefilter_variance_factor, from each run's own noise estimates)
    factor = np.array(factors)  # (seeds, N, 2)
    sigma = white * np.sqrt(factor)
    coverage = (np.abs(theta) <= sigma).mean(axis=(0, 1))
    print(f"design factor dK, dC {factor.mean(axis=(0, 1)).round(3).tolist()} (relative spread "
          f"{(factor.std(axis=(0, 1)) / factor.mean(axis=(0, 1))).round(3).tolist()}): "
          f"coverage of 1 sigma {(100 * coverage).round(0).tolist()} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
