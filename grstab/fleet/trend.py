"""Trends across runs: per rotor, the identified deviations and the μ margins against run time.

Each run (an analysed bag, :class:`grstab.fleet.runs.BagRow`) gives one point per quantity: the
final margin of each uncertain set, and the final identified deviation of each blade's stiffness
and damping with its standard deviation. Per rotor and quantity a straight line is fitted against
two clocks: calendar time (days since the rotor's first run, from the bags' start times) and
run-hours (the data hours analysed up to the end of each run).

The fit (:func:`fit_line`) is weighted least squares with the identification's standard deviations
as weights where there are any (the deviations), ordinary least squares otherwise (the margins);
its covariance is scaled by the reduced chi-square when that exceeds 1 (scatter between runs beyond
the stated uncertainties, e.g. aging that is not linear or runs at other conditions), and by the
residual variance for unweighted fits. With two runs an unweighted fit has no uncertainty (None).

The forecast (:meth:`LineFit.crossing`) is where a falling margin line reaches a level: the WARN and
ERROR thresholds of the monitor (:class:`grstab.diagnostics.Thresholds`) and 0, with the standard
deviation of that time by first-order propagation of the fit's covariance,
``var(x*) = (var a + 2 x* cov(a, b) + x*^2 var b) / b^2`` for ``y = a + b x``. A line that does
not fall has no crossing (None).
"""
from __future__ import annotations

import datetime
import math
import pathlib
from dataclasses import dataclass

import numpy as np

from ..diagnostics import Thresholds
from .runs import BagRow

DAY_S = 86400.0
LEVELS = ("warn", "error", "zero")


@dataclass(frozen=True)
class LineFit:
    """``y = intercept + slope x`` from ``points`` points; ``cov`` (2, 2) the covariance of
    (intercept, slope), None when it cannot be estimated (two points, no weights)."""

    intercept: float
    slope: float
    cov: np.ndarray | None
    points: int

    @property
    def slope_std(self) -> float | None:
        return None if self.cov is None else float(math.sqrt(max(self.cov[1, 1], 0.0)))

    def at(self, x: float) -> tuple[float, float | None]:
        """The fitted value at ``x`` and its standard deviation."""
        value = self.intercept + self.slope * x
        if self.cov is None:
            return value, None
        g = np.array([1.0, x])
        return value, float(math.sqrt(max(g @ self.cov @ g, 0.0)))

    def crossing(self, level: float) -> tuple[float | None, float | None]:
        """``x`` where a falling line reaches ``level`` and its standard deviation; (None, None)
        when the slope is not negative."""
        if not self.slope < 0.0:
            return None, None
        x = (level - self.intercept) / self.slope
        if self.cov is None:
            return float(x), None
        g = np.array([1.0, x])
        return float(x), float(math.sqrt(max(g @ self.cov @ g, 0.0)) / abs(self.slope))


def fit_line(x, y, sigma=None) -> LineFit | None:
    """Straight line through ``(x, y)`` (shapes (m,)); ``sigma`` (m,) the standard deviations of
    ``y`` (weighted fit) or None. None with fewer than two distinct ``x``."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    if sigma is not None:
        sigma = np.asarray(sigma, dtype=float)
        keep &= np.isfinite(sigma) & (sigma > 0)
    x, y = x[keep], y[keep]
    if x.size < 2 or np.ptp(x) == 0.0:
        return None
    w = np.ones_like(x) if sigma is None else 1.0 / sigma[keep] ** 2
    design = np.column_stack([np.ones_like(x), x])
    normal = design.T @ (w[:, None] * design)
    cov = np.linalg.inv(normal)
    coef = cov @ (design.T @ (w * y))
    dof = x.size - 2
    residual = y - design @ coef
    chi2 = float(np.sum(w * residual ** 2))
    if sigma is None:
        cov = cov * (chi2 / dof) if dof > 0 else None
    elif dof > 0:
        cov = cov * max(1.0, chi2 / dof)
    return LineFit(float(coef[0]), float(coef[1]), cov, int(x.size))


def _iso(seconds: float | None) -> str | None:
    """Seconds since the epoch as an ISO 8601 UTC date; None when not finite or beyond the calendar
    (a crossing millennia away: a line that hardly falls)."""
    if seconds is None or not math.isfinite(seconds):
        return None
    try:
        return datetime.datetime.fromtimestamp(seconds, tz=datetime.timezone.utc).isoformat(timespec="seconds")
    except (OverflowError, OSError, ValueError):
        return None


@dataclass(frozen=True)
class RunSeries:
    """One rotor's ok runs in time order: ``start_s`` (m,) s since the epoch, ``days`` (m,) since
    its first run, ``run_hours`` (m,) data hours at the end of each run, and the per-run values
    ``values[quantity]`` / ``stds[quantity]`` (m,) (NaN where a run lacks it)."""

    rotor: str
    start_s: np.ndarray
    days: np.ndarray
    run_hours: np.ndarray
    values: dict
    stds: dict
    rows: tuple


def quantity_names(rows: list[BagRow]) -> list[str]:
    """``margin_<set>`` and ``<kind>_deviation_blade<k>`` (1-based) present in the rows."""
    names = []
    for row in rows:
        for name in row.margins:
            names.append(f"margin_{name}")
        for kind in ("stiffness", "damping"):
            for k in range(len(row.deviations.get(f"{kind}_deviation", []))):
                names.append(f"{kind}_deviation_blade{k + 1}")
    return list(dict.fromkeys(sorted(names, key=lambda n: (not n.startswith("margin"), n))))


def _value(row: BagRow, name: str) -> tuple[float, float]:
    if name.startswith("margin_"):
        margin = row.margins.get(name.removeprefix("margin_"))
        return (margin["final"], math.nan) if margin else (math.nan, math.nan)
    kind, blade = name.split("_deviation_blade")
    values, stds = row.deviations.get(f"{kind}_deviation", []), row.deviations.get(f"{kind}_deviation_std", [])
    k = int(blade) - 1
    return (values[k], stds[k]) if k < len(values) and k < len(stds) else (math.nan, math.nan)


def run_series(rows: list[BagRow]) -> list[RunSeries]:
    """The ok rows with a start time grouped by rotor (sorted by rotor name), each in time order."""
    by_rotor: dict[str, list[BagRow]] = {}
    for row in rows:
        if row.status == "ok" and row.start_s is not None:
            by_rotor.setdefault(row.rotor, []).append(row)
    out = []
    for rotor in sorted(by_rotor):
        runs = sorted(by_rotor[rotor], key=lambda r: (r.start_s, r.path))
        start = np.array([r.start_s for r in runs])
        hours = np.cumsum([(r.duration_s or 0.0) / 3600.0 for r in runs])
        names = quantity_names(runs)
        pairs = {n: np.array([_value(r, n) for r in runs]).reshape(len(runs), 2) for n in names}
        out.append(RunSeries(rotor, start, (start - start[0]) / DAY_S, hours,
                             {n: p[:, 0] for n, p in pairs.items()}, {n: p[:, 1] for n, p in pairs.items()},
                             tuple(runs)))
    return out


@dataclass(frozen=True)
class QuantityTrend:
    """The trend of one quantity of one rotor against days and against run-hours (None: too few runs)."""

    rotor: str
    quantity: str
    runs: int
    last_value: float
    last_std: float | None
    by_day: LineFit | None
    by_run_hour: LineFit | None


def _std_or_none(value) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def trends_of(series: RunSeries) -> list[QuantityTrend]:
    """Every quantity's :class:`QuantityTrend` for one rotor."""
    out = []
    for name, values in series.values.items():
        stds = series.stds[name]
        sigma = stds if np.isfinite(stds).any() else None
        ok = np.isfinite(values)
        last = int(np.flatnonzero(ok)[-1]) if ok.any() else len(values) - 1
        out.append(QuantityTrend(series.rotor, name, int(ok.sum()), float(values[last]), _std_or_none(stds[last]),
                                 fit_line(series.days, values, sigma), fit_line(series.run_hours, values, sigma)))
    return out


def threshold_levels(thresholds: Thresholds = Thresholds()) -> dict[str, float]:
    """The margin levels forecast: ``warn``, ``error`` (the monitor's thresholds) and ``zero``."""
    return {"warn": thresholds.margin_warn, "error": thresholds.margin_error, "zero": 0.0}


def forecast_of(trend: QuantityTrend, series: RunSeries, levels: dict[str, float]) -> dict:
    """Per level: the date (ISO, UTC) and run-hours at which the margin line reaches it, with their
    standard deviations (days, hours); None where the line does not fall."""
    out = {}
    for level, value in levels.items():
        day, day_std = trend.by_day.crossing(value) if trend.by_day else (None, None)
        hours, hours_std = trend.by_run_hour.crossing(value) if trend.by_run_hour else (None, None)
        date = _iso(series.start_s[0] + day * DAY_S) if day is not None else None
        if date is None:
            day = day_std = hours = hours_std = None
        out[level] = {"date": date,
                      "days_from_first_run": day, "days_std": day_std, "run_hours": hours, "run_hours_std": hours_std}
    return out


def trend_rows(rows: list[BagRow], thresholds: Thresholds = Thresholds()) -> list[dict]:
    """The trend table: one row per rotor and quantity (flat, for CSV and Parquet)."""
    levels = threshold_levels(thresholds)
    table = []
    for series in run_series(rows):
        for trend in trends_of(series):
            row = {"rotor": trend.rotor, "quantity": trend.quantity, "runs": trend.runs,
                   "first_run": _iso(series.start_s[0]), "last_run": _iso(series.start_s[-1]),
                   "run_hours": float(series.run_hours[-1]), "last_value": trend.last_value, "last_std": trend.last_std}
            for clock, fit in (("day", trend.by_day), ("run_hour", trend.by_run_hour)):
                row[f"slope_per_{clock}"] = fit.slope if fit else None
                row[f"slope_per_{clock}_std"] = fit.slope_std if fit else None
            if trend.by_day:
                row["fitted_last"], row["fitted_last_std"] = trend.by_day.at(float(series.days[-1]))
            else:
                row["fitted_last"], row["fitted_last_std"] = None, None
            forecast = forecast_of(trend, series, levels) if trend.quantity.startswith("margin_") else {}
            for level in LEVELS:
                f = forecast.get(level, {})
                row[f"{level}_date"] = f.get("date")
                row[f"{level}_days_std"] = f.get("days_std")
                row[f"{level}_run_hours"] = f.get("run_hours")
                row[f"{level}_run_hours_std"] = f.get("run_hours_std")
            table.append(row)
    return table


def rotor_summaries(rows: list[BagRow], thresholds: Thresholds = Thresholds()) -> list[dict]:
    """Per rotor (worst first: the earliest forecast margin of 0, then the smallest last margin):
    runs, failures, the last run's level and smallest margin, the earliest forecast of each level
    over the uncertain sets, and every quantity's trend (slope per day and per run-hour with std)."""
    levels = threshold_levels(thresholds)
    failed: dict[str, int] = {}
    for row in rows:
        if row.status != "ok":
            failed[row.rotor] = failed.get(row.rotor, 0) + 1
    out = []
    for series in run_series(rows):
        last = series.rows[-1]
        trends = trends_of(series)
        forecast = {level: None for level in levels}
        for trend in trends:
            if not trend.quantity.startswith("margin_"):
                continue
            for level, f in forecast_of(trend, series, levels).items():
                if f["date"] is not None and (forecast[level] is None
                                              or f["days_from_first_run"] < forecast[level]["days_from_first_run"]):
                    forecast[level] = {**f, "set": trend.quantity.removeprefix("margin_")}
        out.append({
            "rotor": series.rotor, "runs": len(series.rows), "failed": failed.pop(series.rotor, 0),
            "first_run": _iso(series.start_s[0]), "last_run": _iso(series.start_s[-1]),
            "run_hours": float(series.run_hours[-1]), "last_level": last.final_level,
            "last_min_margin": last.min_margin, "forecast": forecast,
            "trends": {t.quantity: {"last_value": t.last_value, "last_std": t.last_std,
                                    "slope_per_day": t.by_day.slope if t.by_day else None,
                                    "slope_per_day_std": t.by_day.slope_std if t.by_day else None,
                                    "slope_per_run_hour": t.by_run_hour.slope if t.by_run_hour else None,
                                    "slope_per_run_hour_std": t.by_run_hour.slope_std if t.by_run_hour else None}
                       for t in trends}})
    for rotor, count in sorted(failed.items()):  # rotors of which no bag could be analysed
        out.append({"rotor": rotor, "runs": 0, "failed": count, "forecast": {level: None for level in levels},
                    "trends": {}, "last_level": None, "last_min_margin": None})

    def badness(entry):
        zero = entry["forecast"].get("zero")
        margin = entry.get("last_min_margin")
        return (zero["days_from_first_run"] if zero else math.inf, margin if margin is not None else math.inf)

    return sorted(out, key=badness)


def write_table(table: list[dict], path_stem: str | pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """``table`` (rows of equal keys) as ``<stem>.csv`` and ``<stem>.parquet`` (pyarrow); returns both paths."""
    import pyarrow as pa
    import pyarrow.csv
    import pyarrow.parquet

    stem = pathlib.Path(path_stem)
    arrow = pa.Table.from_pylist(table) if table else pa.table({})
    csv, parquet = stem.with_suffix(".csv"), stem.with_suffix(".parquet")
    pyarrow.csv.write_csv(arrow, csv)
    pyarrow.parquet.write_table(arrow, parquet)
    return csv, parquet


def run_rows(rows: list[BagRow]) -> list[dict]:
    """The per-run table: one flat row per bag (margins, deviations per blade, levels)."""
    table = []
    names = quantity_names([r for r in rows if r.status == "ok"])
    for row in rows:
        flat = {"path": row.path, "rotor": row.rotor, "status": row.status, "error": row.error,
                "start_time": row.start_time, "duration_s": row.duration_s, "final_level": row.final_level,
                "min_margin": row.min_margin, "first_warn_s": row.first_warn_s, "first_error_s": row.first_error_s,
                "seconds": row.seconds, "cached": row.cached, "output": row.output}
        for name in names:
            value, std = _value(row, name) if row.status == "ok" else (math.nan, math.nan)
            flat[name] = value if math.isfinite(value) else None
            if not name.startswith("margin_"):
                flat[f"{name}_std"] = std if math.isfinite(std) else None
        table.append(flat)
    return table


def plot_fleet(rows: list[BagRow], path, thresholds: Thresholds = Thresholds()) -> pathlib.Path:
    """The fleet report: one row per rotor, worst first; left the margins of each set against days
    (fit and its 1-sigma band, the WARN/ERROR thresholds, the forecast crossings), right the
    identified per-blade deviations with their standard deviations and fitted lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = pathlib.Path(path)
    order = [s["rotor"] for s in rotor_summaries(rows, thresholds)]
    series = {s.rotor: s for s in run_series(rows)}
    order = [r for r in order if r in series]
    levels = threshold_levels(thresholds)
    fig, axes = plt.subplots(max(len(order), 1), 2, figsize=(11, 2.4 * max(len(order), 1) + 0.6), squeeze=False)
    for i, rotor in enumerate(order):
        s = series[rotor]
        span = np.linspace(0.0, max(float(s.days[-1]), 1e-9) * 1.5, 50)
        ax_m, ax_d = axes[i]
        for trend in trends_of(s):
            values, stds = s.values[trend.quantity], s.stds[trend.quantity]
            if trend.quantity.startswith("margin_"):
                label = trend.quantity.removeprefix("margin_")
                line = ax_m.plot(s.days, 100 * values, "o", label=label)[0]
                if trend.by_day:
                    fitted = np.array([trend.by_day.at(x) for x in span], dtype=object)
                    y = np.array([v for v, _ in fitted], dtype=float)
                    ax_m.plot(span, 100 * y, "-", color=line.get_color(), lw=1)
                    if trend.by_day.cov is not None:
                        sd = np.array([e for _, e in fitted], dtype=float)
                        ax_m.fill_between(span, 100 * (y - sd), 100 * (y + sd), color=line.get_color(), alpha=0.2)
                    for level, value in levels.items():
                        x, _ = trend.by_day.crossing(value)
                        if x is not None and 0.0 <= x <= span[-1]:
                            ax_m.plot([x], [100 * value], "v", color=line.get_color())
            else:
                kind = "dK" if trend.quantity.startswith("stiffness") else "dC"
                blade = trend.quantity.rsplit("blade", 1)[1]
                line = ax_d.errorbar(s.days, 100 * values, yerr=100 * np.nan_to_num(stds), fmt="s" if kind == "dK" else "^",
                                     ms=3, label=f"{kind} {blade}")[0]
                if trend.by_day:
                    ax_d.plot(span, 100 * (trend.by_day.intercept + trend.by_day.slope * span), "-",
                              color=line.get_color(), lw=0.8)
        ax_m.axhline(100 * levels["warn"], color="orange", ls="--", lw=1)
        ax_m.axhline(100 * levels["error"], color="red", ls="--", lw=1)
        ax_m.axhline(0.0, color="black", lw=0.8)
        ax_m.set_ylabel(f"{rotor}\nmu margin (%)")
        ax_d.set_ylabel("identified deviation (%)")
        ax_m.legend(fontsize=7, loc="best")
        ax_d.legend(fontsize=6, ncol=4, loc="best")
    axes[-1, 0].set_xlabel("days since the rotor's first run")
    axes[-1, 1].set_xlabel("days since the rotor's first run")
    fig.suptitle("grstab fleet: margins and identified aging per rotor (worst first); v = forecast crossing of "
                 "WARN / ERROR / 0", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
