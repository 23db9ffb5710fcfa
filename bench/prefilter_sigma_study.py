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
of the 1-sigma interval it would give (target 68 %). Then the factor from the design alone
(:func:`design_factor`): the prefiltered equation error's spectrum and the regressors' from the
model, the prefilter and the preset's noise figures, no data (a preset without fused channels
only). A study, not part of ``make bench``.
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
from grstab.estimate import ChannelReconstruction  # noqa: E402
from grstab.sensors import PRESETS  # noqa: E402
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


def design_factor(rotor, design, angle_noise_std: float, hub_noise_std: float) -> np.ndarray:
    """Sandwich over white-error variance of the window mean, (dK, dC), from the design alone.

    The equation error of the prefiltered blade equation is ``F (A n_phi + S n_u)`` (``A = J s^2
    + C s + K_eff`` the blade's lag operator, white angle and hub-acceleration noise), the
    regressors ``F phi`` and ``s F phi`` with ``phi = -S U / A`` for a hub term ``U`` flat near the
    lag frequency. For a scalar regressor of spectrum ``R`` and an error of spectrum ``S_e`` the
    sandwich variance over the white one is ``mean(R S_e) / (mean(R) mean(S_e))``, the means over
    a uniform grid of the decimated band."""
    import math

    from scipy import signal

    w = np.linspace(0.05, 2 * math.pi * 0.9 * design.fs / design.decimation / 2, 200000)
    s = 1j * w
    lowpass = signal.freqs_zpk(*signal.butter(8, 2 * math.pi * design.lowpass_hz, analog=True, output="zpk"), worN=w)[1]
    prefilter = design.omega_f**2 * s / ((s**2 + 2 * design.zeta_f * design.omega_f * s + design.omega_f**2)
                                         * (s + design.omega_hp)) * lowpass
    inertia, damping = float(rotor.inertia[0]), float(rotor.lag_damping[0])
    moment = float(np.atleast_1d(rotor.static_moment)[0])
    k_eff = float(rotor.lag_stiffness[0] + np.atleast_1d(rotor.hinge_offset)[0] * moment * rotor.omega_nominal**2)
    lag = inertia * s**2 + damping * s + k_eff
    error = np.abs(prefilter) ** 2 * (np.abs(lag) ** 2 * angle_noise_std**2 + moment**2 * hub_noise_std**2)
    regressor = np.abs(prefilter / lag) ** 2
    return np.array([np.sum(r * error) * w.size / (np.sum(r) * np.sum(error)) for r in (regressor, w**2 * regressor)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=16)
    parser.add_argument("--preset", default="minimal")
    args = parser.parse_args(argv)
    rotor = preset("sanches2013")
    runs = []
    for seed in range(args.seeds):
        identifiers, _ = simulate_identifiers(rotor, args.preset, seed, 10.0, ("lag_angle",))
        runs.append(window_estimate(identifiers["lag_angle"].block_sums()))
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
    channels = PRESETS[args.preset].channels
    if channels["lag_rate"].present or channels["lag_acceleration"].present:
        print("design factor: only for a preset without measured lag rates and accelerations (no fusion)")
        return 0
    design = ChannelReconstruction(rotor, 1.0 / DT, prefilter_always=True).design
    factor = design_factor(rotor, design, channels["lag_angle"].noise_std, channels["hub_acceleration"].noise_std)
    sigma = white * np.sqrt(factor)
    coverage = (np.abs(theta) <= sigma).mean(axis=(0, 1))
    print(f"design factor dK, dC {factor.round(3).tolist()}: coverage of 1 sigma {(100 * coverage).round(0).tolist()} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
