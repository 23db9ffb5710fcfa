"""Stability maps: the largest characteristic multiplier over a grid of rotor speed x parameter
deviation, by the batched switched Floquet approximation (spec 02, section 2.2), written as CSV
and drawn as a PNG with the stability boundary ``|mu| = 1``.

A deviation ``delta`` is applied to every blade in ``blades`` at once (``None``: all blades, the
symmetric deviation; ``(3,)``: blade 4 alone), relative to the given (possibly aged) rotor, as in
:class:`grstab.lft.UncertainLTP`.
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np

from .floquet import max_multiplier
from .lft import UncertainLTP
from .model import Rotor

@dataclass(frozen=True)
class StabilityMap:
    """``max_multiplier[i, j]``: largest multiplier modulus at ``omega[i]`` (rad/s) and deviation
    ``delta[j]`` of ``uncertain`` on ``blades`` (0-based, ``None``: all), switched Floquet with
    ``n_h`` sub-intervals per period."""

    rotor_name: str
    omega: np.ndarray
    delta: np.ndarray
    max_multiplier: np.ndarray
    uncertain: str
    blades: tuple[int, ...] | None
    n_h: int

    @property
    def stable(self) -> np.ndarray:
        """Boolean (n_omega, n_delta): every multiplier inside the unit circle."""
        return self.max_multiplier < 1.0


def stability_map(rotor: Rotor, omegas, deltas, uncertain: str = "stiffness", blades=None,
                  n_h: int = 100) -> StabilityMap:
    """Largest multiplier on the grid ``omegas`` (rad/s, shape (n_omega,)) x ``deltas`` (shape (n_delta,)).

    ``uncertain``: ``"stiffness"`` or ``"damping"``; ``blades``: 0-based indices deviating together
    (``None``: all). Each speed has its own period ``2 pi / omega``; all deviations of one speed are
    evaluated in one batched switched-monodromy call (:meth:`UncertainLTP.switched_monodromy`).
    """
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    deltas = np.atleast_1d(np.asarray(deltas, dtype=float))
    if omegas.ndim != 1 or deltas.ndim != 1 or omegas.size == 0 or deltas.size == 0:
        raise ValueError("omegas, deltas: expected non-empty 1-D arrays")
    if uncertain not in ("stiffness", "damping"):
        raise ValueError(f"uncertain: expected 'stiffness' or 'damping', got {uncertain!r}")
    models = [UncertainLTP(rotor, w, uncertain, blades) for w in omegas]
    delta_vectors = deltas[:, None] * np.ones(models[0].p)  # the same deviation on every chosen blade
    result = np.stack([max_multiplier(m.switched_monodromy(delta_vectors, n_h)) for m in models])
    return StabilityMap(rotor_name=rotor.name, omega=omegas, delta=deltas, max_multiplier=result,
                        uncertain=uncertain, blades=models[0].blades if blades is not None else None, n_h=int(n_h))


@dataclass(frozen=True)
class MonteCarloStudy:
    """Probability of instability against rotor speed under random per-blade aging.

    ``deviations`` (m, p): the drawn relative deviations of ``uncertain`` (one column per blade of
    ``blades``, 0-based, ``None``: all); ``max_multiplier[i, s]``: largest multiplier modulus at
    ``omega[i]`` (rad/s) with draw ``s`` (switched Floquet, ``n_h`` sub-intervals per period)."""

    rotor_name: str
    omega: np.ndarray
    deviations: np.ndarray
    max_multiplier: np.ndarray
    uncertain: str
    blades: tuple[int, ...] | None
    n_h: int

    @property
    def probability(self) -> np.ndarray:
        """Fraction of the draws that are unstable (max |mu| >= 1) at each speed, shape (n_omega,)."""
        return np.mean(self.max_multiplier >= 1.0, axis=1)

    @property
    def probability_std(self) -> np.ndarray:
        """Binomial standard error of :attr:`probability`, sqrt(p (1 - p) / m), shape (n_omega,)."""
        p = self.probability
        return np.sqrt(p * (1.0 - p) / self.deviations.shape[0])


def draw_deviations(samples: int, n_blades: int, mean: float = 0.0, std: float = 0.05, seed: int = 0) -> np.ndarray:
    """``samples`` independent per-blade relative deviations, normal (``mean``, ``std``) and clipped
    at -1 (a property cannot go negative), shape (samples, n_blades); seeded (numpy's default
    generator), so a study repeats exactly."""
    if samples < 1 or n_blades < 1:
        raise ValueError(f"samples, n_blades: must be positive, got {samples}, {n_blades}")
    if not (np.isfinite(mean) and np.isfinite(std) and std >= 0.0):
        raise ValueError(f"mean, std: expected finite values and std >= 0, got {mean}, {std}")
    draws = np.random.default_rng(seed).normal(mean, std, size=(samples, n_blades))
    return np.maximum(draws, -1.0)


def monte_carlo(rotor: Rotor, omegas, deviations, uncertain: str = "stiffness", blades=None,
                n_h: int = 100) -> MonteCarloStudy:
    """Largest multiplier at each speed of ``omegas`` (rad/s, (n_omega,)) for each row of
    ``deviations`` ((m, p), p = the number of ``blades``, each blade its own deviation), one
    batched switched-monodromy call per speed."""
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    deviations = np.atleast_2d(np.asarray(deviations, dtype=float))
    if omegas.ndim != 1 or omegas.size == 0:
        raise ValueError("omegas: expected a non-empty 1-D array")
    models = [UncertainLTP(rotor, w, uncertain, blades) for w in omegas]
    if deviations.shape[1] != models[0].p:
        raise ValueError(f"deviations: expected {models[0].p} columns (one per uncertain blade), got {deviations.shape[1]}")
    result = np.stack([max_multiplier(m.switched_monodromy(deviations, n_h)) for m in models])
    return MonteCarloStudy(rotor_name=rotor.name, omega=omegas, deviations=deviations, max_multiplier=result,
                           uncertain=uncertain, blades=models[0].blades if blades is not None else None, n_h=int(n_h))


def write_monte_carlo_csv(study: MonteCarloStudy, path) -> pathlib.Path:
    """One row per speed: ``omega_rad_s, probability_unstable, probability_std, median_max_multiplier``."""
    path = pathlib.Path(path)
    table = np.column_stack([study.omega, study.probability, study.probability_std,
                             np.median(study.max_multiplier, axis=1)])
    np.savetxt(path, table, delimiter=",", header="omega_rad_s,probability_unstable,probability_std,"
               "median_max_multiplier", comments="", fmt="%.10g")
    return path


def plot_monte_carlo(study: MonteCarloStudy, path, label: str = "") -> pathlib.Path:
    """PNG of the probability of instability against rotor speed (with its binomial 1-sigma band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = pathlib.Path(path)
    fig, ax = plt.subplots(figsize=(7, 4))
    p, sd = study.probability, study.probability_std
    ax.plot(study.omega, p, "o-", ms=3, label="P(unstable)")
    ax.fill_between(study.omega, np.clip(p - sd, 0, 1), np.clip(p + sd, 0, 1), alpha=0.25, label="1 sigma (binomial)")
    ax.set_xlabel("rotor speed Omega (rad/s)")
    ax.set_ylabel("probability of instability")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{study.rotor_name}: random {study.uncertain} aging of {_blades_label(study)}, "
                 f"{study.deviations.shape[0]} draws{label} (n_h = {study.n_h})", fontsize=9)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def unstable_intervals(x, max_multiplier_values, tol: float = 0.0) -> list[tuple[float, float]]:
    """Intervals of ``x`` (sorted, shape (m,)) where ``max|mu| > 1 + tol``, ends located by linear
    interpolation between grid points (a grid end if unstable there).

    ``tol`` matters for undamped (conservative) rotors, whose stable multipliers sit on the unit
    circle: round-off alone can put ``max|mu|`` slightly above 1.
    """
    if not tol >= 0.0:
        raise ValueError(f"tol: must be non-negative, got {tol}")
    x = np.asarray(x, dtype=float)
    excess = np.asarray(max_multiplier_values, dtype=float) - 1.0 - tol
    if x.shape != excess.shape or x.ndim != 1:
        raise ValueError(f"x, max_multiplier_values: expected equal 1-D shapes, got {x.shape}, {excess.shape}")

    def crossing(i):  # between i and i + 1, where the sign of excess changes
        return float(x[i] - excess[i] * (x[i + 1] - x[i]) / (excess[i + 1] - excess[i]))

    intervals, start = [], (float(x[0]) if excess[0] > 0 else None)
    for i in range(x.size - 1):
        if excess[i] <= 0 < excess[i + 1]:
            start = crossing(i)
        elif excess[i] > 0 >= excess[i + 1]:
            intervals.append((start, crossing(i)))
            start = None
    if start is not None:
        intervals.append((start, float(x[-1])))
    return intervals


def _blades_label(smap: StabilityMap | MonteCarloStudy) -> str:
    return "all blades" if smap.blades is None else "blade " + ",".join(str(k + 1) for k in smap.blades)


def write_csv(smap: StabilityMap, path) -> pathlib.Path:
    """One row per grid point: ``omega_rad_s, delta, max_multiplier`` (long format, with a header)."""
    path = pathlib.Path(path)
    omega, delta = np.meshgrid(smap.omega, smap.delta, indexing="ij")
    table = np.column_stack([omega.ravel(), delta.ravel(), smap.max_multiplier.ravel()])
    header = "omega_rad_s,delta,max_multiplier"
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.10g")
    return path


def plot(smap: StabilityMap, path) -> pathlib.Path:
    """PNG of ``max|mu|`` over the grid with the ``|mu| = 1`` boundary (a line plot when one axis
    has a single value)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.colors
    import matplotlib.pyplot as plt

    path = pathlib.Path(path)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    title = f"{smap.rotor_name}: largest multiplier, {smap.uncertain} deviation of {_blades_label(smap)} (n_h = {smap.n_h})"
    if smap.omega.size > 1 and smap.delta.size > 1:
        straddles = smap.max_multiplier.min() < 1.0 < smap.max_multiplier.max()
        # Diverging colours centred on |mu| = 1: blue stable, red unstable.
        norm = matplotlib.colors.TwoSlopeNorm(vcenter=1.0) if straddles else None
        mesh = ax.pcolormesh(smap.omega, 100.0 * smap.delta, smap.max_multiplier.T, shading="auto",
                             cmap="RdBu_r", norm=norm)
        fig.colorbar(mesh, ax=ax, label="max |mu|")
        if straddles:
            ax.contour(smap.omega, 100.0 * smap.delta, smap.max_multiplier.T, levels=[1.0], colors="black", linewidths=2)
            ax.plot([], [], color="black", label="stability boundary |mu| = 1")
            ax.legend(loc="best")
        ax.set_xlabel("rotor speed Omega (rad/s)")
        ax.set_ylabel(f"{smap.uncertain} deviation (%)")
    else:
        along_omega = smap.omega.size > 1
        x = smap.omega if along_omega else 100.0 * smap.delta
        ax.plot(x, smap.max_multiplier.ravel(), label="max |mu|")
        ax.axhline(1.0, color="red", linestyle="--", label="stability boundary |mu| = 1")
        ax.set_xlabel("rotor speed Omega (rad/s)" if along_omega else f"{smap.uncertain} deviation (%)")
        ax.set_ylabel("max |mu|")
        ax.legend(loc="best")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
