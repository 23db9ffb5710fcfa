"""Stability charts of a system over two of its parameters (e.g. the Ince-Strutt chart of the
Mathieu equation): the largest characteristic multiplier on a grid, by the batched switched
Floquet approximation (:func:`grstab.floquet.switched_monodromy`), as CSV and PNG.
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np

from ..floquet import max_multiplier, switched_monodromy

DEFAULT_TOL = 1e-6
"""A point is stable where ``max|mu| <= 1 + tol``: conservative systems (the undamped Mathieu
equation) have their stable multipliers on the unit circle, where round-off moves the modulus by
up to about ``sqrt(eps)`` near a double multiplier."""


@dataclass(frozen=True)
class ParameterMap:
    """``max_multiplier[i, j]`` at ``x_name = x[i]``, ``y_name = y[j]`` (the other parameters
    ``fixed``), switched Floquet with ``n_h`` sub-intervals per period."""

    system: str
    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    max_multiplier: np.ndarray
    fixed: dict
    n_h: int
    tol: float

    @property
    def stable(self) -> np.ndarray:
        """Boolean (nx, ny): ``max|mu| <= 1 + tol``."""
        return self.max_multiplier <= 1.0 + self.tol


def parameter_map(factory, x_name: str, x_values, y_name: str, y_values, fixed=None, n_h: int = 200,
                  tol: float = DEFAULT_TOL, name: str | None = None) -> ParameterMap:
    """Largest multiplier of ``factory(**fixed, x_name=x, y_name=y)`` (a linear periodic system, or
    the linearisation ``state_matrix`` of a nonlinear one) on the grid ``x_values`` (nx,) x
    ``y_values`` (ny,). ``A`` is held at the start of each of ``n_h`` sub-intervals of the period
    (which may depend on the parameters); one batched switched call per ``x``."""
    x = np.atleast_1d(np.asarray(x_values, dtype=float))
    y = np.atleast_1d(np.asarray(y_values, dtype=float))
    if x.ndim != 1 or y.ndim != 1 or x.size == 0 or y.size == 0:
        raise ValueError("x_values, y_values: expected non-empty 1-D arrays")
    if x_name == y_name:
        raise ValueError(f"x_name, y_name: two different parameters needed, got {x_name!r} twice")
    if int(n_h) != n_h or n_h < 1:
        raise ValueError(f"n_h: must be a positive integer, got {n_h}")
    fixed = dict(fixed or {})
    phase = np.arange(int(n_h)) / int(n_h)
    result = np.empty((x.size, y.size))
    first = None
    for i, xv in enumerate(x):
        systems = [factory(**{**fixed, x_name: float(xv), y_name: float(yv)}) for yv in y]
        first = first or systems[0]
        periods = np.array([s.period for s in systems])
        stack = np.stack([s.state_matrix(s.period * phase) for s in systems])
        result[i] = max_multiplier(switched_monodromy(stack, periods / int(n_h)))
    label = name or getattr(first, "name", "system").split("(")[0]
    return ParameterMap(system=label, x_name=x_name, x=x, y_name=y_name, y=y, max_multiplier=result, fixed=fixed,
                        n_h=int(n_h), tol=float(tol))


def boundaries(x, stable) -> list[float]:
    """Midpoints ``(x[i] + x[i+1]) / 2`` where the stability along ``x`` (sorted) changes."""
    stable = np.asarray(stable, dtype=bool)
    x = np.asarray(x, dtype=float)
    change = np.flatnonzero(stable[1:] != stable[:-1])
    return [0.5 * (x[i] + x[i + 1]) for i in change]


def write_csv(pmap: ParameterMap, path) -> pathlib.Path:
    """Long format, a header ``<x_name>,<y_name>,max_multiplier,stable``, one row per grid point."""
    path = pathlib.Path(path)
    xx, yy = np.meshgrid(pmap.x, pmap.y, indexing="ij")
    table = np.column_stack([xx.ravel(), yy.ravel(), pmap.max_multiplier.ravel(), pmap.stable.ravel()])
    np.savetxt(path, table, delimiter=",", header=f"{pmap.x_name},{pmap.y_name},max_multiplier,stable",
               comments="", fmt=["%.10g", "%.10g", "%.10g", "%d"])
    return path


def plot(pmap: ParameterMap, path, curves=None, title: str | None = None) -> pathlib.Path:
    """PNG: unstable points shaded by ``log10 max|mu|``, stable ones white, the boundary drawn;
    ``curves``: optional ``[(label, x_values, y_values), ...]`` drawn on top (reference curves)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = pathlib.Path(path)
    fig, ax = plt.subplots(figsize=(7, 5))
    growth = np.log10(np.maximum(pmap.max_multiplier, 1e-300))
    shown = np.where(pmap.stable, np.nan, growth)
    if np.any(~pmap.stable):
        mesh = ax.pcolormesh(pmap.x, pmap.y, shown.T, shading="auto", cmap="Reds",
                             vmin=0.0, vmax=max(float(np.nanmax(shown)), 1e-6))
        fig.colorbar(mesh, ax=ax, label="log10 max |mu| (unstable points)")
        if pmap.x.size > 1 and pmap.y.size > 1 and np.any(pmap.stable):
            ax.contour(pmap.x, pmap.y, pmap.stable.T.astype(float), levels=[0.5], colors="black", linewidths=1.0)
    for label, cx, cy in curves or []:
        ax.plot(cx, cy, linestyle="--", linewidth=1.0, label=label)
    if curves:
        ax.legend(loc="upper left", fontsize=8)
    ax.set_xlim(pmap.x.min(), pmap.x.max())
    ax.set_ylim(pmap.y.min(), pmap.y.max())
    ax.set_xlabel(pmap.x_name)
    ax.set_ylabel(pmap.y_name)
    fixed = ", ".join(f"{k} = {v:g}" for k, v in pmap.fixed.items())
    ax.set_title(title or f"{pmap.system}: stable (white) and unstable (red){', ' + fixed if fixed else ''}; "
                          f"switched Floquet, n_h = {pmap.n_h}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
