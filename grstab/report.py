"""Time series, summary and report figure of a recorded (or analysed) grstab bag.

Reads the topics of the suite from a bag (:class:`grstab.bag.BagReader`) into plain arrays
(:class:`BagSeries`), summarises them (:func:`summarize`: margin over time, first WARN/ERROR of
the stability status, identified aging, the true ground-resonance onset when the bag has the
simulator's truth) and draws the report figure (:func:`plot_report`). Used by ``grstab plot``,
``grstab analyze-bag`` and ``make demo``.
"""
from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field

import numpy as np

from . import diagnostics
from .bag import BagReader
from .bag.errors import BagError
from .floquet import max_multiplier, monodromy
from .model import Rotor
from .outputs import BLADE_HEALTH, DIAGNOSTICS, LCE, MARGIN, ROTOR_STATE, SIM_TRUTH, TOPICS, pipeline_status_name
from .presets import PRESETS, preset

SERIES_TOPICS = (ROTOR_STATE, SIM_TRUTH, LCE, MARGIN, BLADE_HEALTH, DIAGNOSTICS)

PLOT_SAMPLES = 20000  # rotor-state samples kept for the traces (decimated beyond)


def _stamp_s(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


@dataclass
class BagSeries:
    """The suite's topics of one bag as arrays; times in s (header stamps). Empty where absent."""

    state_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lag_angle: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # rad (m, N)
    hub_displacement: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # m (m, 2)
    state_count: int = 0
    truth_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    truth_dk: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    truth_dc: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    truth_omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    truth_preset: str = ""
    truth_damper_law: tuple = ()
    truth_damper_slope: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    lce_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lce_largest: np.ndarray = field(default_factory=lambda: np.zeros(0))  # 1/s
    lce_converged: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    lce_regime: list = field(default_factory=list)
    margin: dict = field(default_factory=dict)  # uncertain -> dict of arrays (t, margin, mu_upper, ...)
    health_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    health_dk: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    health_dk_std: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    health_dc: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    health_dc_std: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    status: dict = field(default_factory=dict)  # status name -> (t array, level array, last message)
    # stability status: data time of the newest sample behind each level (the monitor's value
    # ``data_stamp_s``; the header stamp when absent). Behind the header stamp by the monitor's backlog.
    stability_data_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stability_messages: list = field(default_factory=list)  # the stability status's message, per status


def read_series(bag_path, *, with_rotor_state: bool = True) -> BagSeries:
    """Read a bag's suite topics into a :class:`BagSeries` (topics it lacks stay empty).

    Raises :class:`grstab.bag.errors.BagError` for a bag that cannot be read, for one without a
    message on the suite topics, and for one whose suite topics hold other types or messages without
    the expected fields.
    """
    with BagReader(bag_path) as reader:
        wanted = [t for t in SERIES_TOPICS if t in reader.topics]
        if not with_rotor_state and ROTOR_STATE in wanted:
            wanted.remove(ROTOR_STATE)
        if not wanted:
            raise BagError(f"{bag_path} has none of the grstab topics (it has: {', '.join(reader.topics) or 'none'})")
        for topic in wanted:
            if reader.topics[topic].type != TOPICS[topic].type_name:
                raise BagError(f"{bag_path}: {topic} holds {reader.topics[topic].type}, not {TOPICS[topic].type_name}")
        if not any(reader.topics[t].message_count for t in wanted):  # a figure of empty axes would hide it
            raise BagError(f"{bag_path} has no message on its grstab topics ({', '.join(wanted)}): "
                           f"an empty recording?")
        state_total = reader.topics[ROTOR_STATE].message_count if ROTOR_STATE in wanted else 0
        stride = max(1, math.ceil(state_total / PLOT_SAMPLES))
        rows: dict[str, list] = {t: [] for t in wanted}
        state_index = 0
        for item in reader.messages(wanted):
            msg = item.message
            if item.topic == ROTOR_STATE:
                state_index += 1
                if (state_index - 1) % stride:
                    continue
            rows[item.topic].append(msg)
    try:
        return series_from_messages(rows, state_total)
    except (AttributeError, IndexError, TypeError, ValueError) as exc:
        raise BagError(f"{bag_path}: the messages do not have the fields of the grstab types ({exc}); "
                       f"their stored schemas differ from the installed ones") from None


def series_from_messages(rows: dict, state_total: int) -> BagSeries:
    """The :class:`BagSeries` of decoded messages: ``rows`` maps each suite topic to its messages
    in log-time order (objects with the .msg fields as attributes; the rotor state decimated as
    :func:`read_series` does, ``state_total`` messages before); what :func:`grstab.analyze.analyze_bag`
    builds from the messages it writes, without reading its output again."""
    out = BagSeries(state_count=state_total)
    if rows.get(ROTOR_STATE):
        msgs = rows[ROTOR_STATE]
        # the traces show the samples of the common blade count (the monitor rejects the others)
        lengths = [len(m.lag_angle) for m in msgs]
        blades = max(set(lengths), key=lengths.count)
        msgs = [m for m, n in zip(msgs, lengths) if n == blades and len(m.hub_displacement) == 2]
        out.state_t = np.array([_stamp_s(m.header) for m in msgs])
        out.lag_angle = np.array([list(m.lag_angle) for m in msgs])
        out.hub_displacement = np.array([list(m.hub_displacement) for m in msgs])
    if rows.get(SIM_TRUTH):
        msgs = rows[SIM_TRUTH]
        out.truth_t = np.array([_stamp_s(m.header) for m in msgs])
        out.truth_dk = np.array([list(m.stiffness_deviation) for m in msgs])
        out.truth_dc = np.array([list(m.damping_deviation) for m in msgs])
        out.truth_omega = np.array([m.omega for m in msgs])
        out.truth_preset = msgs[-1].preset
        out.truth_damper_law = tuple(msgs[-1].damper_law)
        out.truth_damper_slope = np.array([list(m.damper_slope) for m in msgs])
    if rows.get(LCE):
        msgs = rows[LCE]
        out.lce_t = np.array([_stamp_s(m.header) for m in msgs])
        out.lce_largest = np.array([m.exponents[0] if len(m.exponents) else np.nan for m in msgs])
        out.lce_converged = np.array([bool(m.converged) for m in msgs])
        out.lce_regime = [m.regime for m in msgs]
    for m in rows.get(MARGIN, []):
        d = out.margin.setdefault(m.uncertain, {k: [] for k in (
            "t", "margin", "mu_upper", "mu_lower", "nominal_multiplier", "worst_multiplier", "confirmed", "seconds",
            "time_to_instability", "time_to_instability_std")})
        d["t"].append(_stamp_s(m.header))
        d["margin"].append(m.margin)
        d["mu_upper"].append(m.mu_upper)
        d["mu_lower"].append(m.mu_lower)
        d["nominal_multiplier"].append(m.floquet_max_multiplier_nominal)
        d["worst_multiplier"].append(m.floquet_max_multiplier_at_worst)
        d["confirmed"].append(bool(m.floquet_confirmed))
        d["seconds"].append(m.compute_time)
        # bags recorded before the forecast existed have no such fields: no forecast (inf)
        d["time_to_instability"].append(getattr(m, "time_to_instability_s", float("inf")))
        d["time_to_instability_std"].append(getattr(m, "time_to_instability_std_s", float("inf")))
    out.margin = {k: {name: np.array(v) for name, v in d.items()} for k, d in out.margin.items()}
    if rows.get(BLADE_HEALTH):
        msgs = rows[BLADE_HEALTH]
        out.health_t = np.array([_stamp_s(m.header) for m in msgs])
        out.health_dk = np.array([list(m.stiffness_deviation) for m in msgs])
        out.health_dk_std = np.array([list(m.stiffness_deviation_std) for m in msgs])
        out.health_dc = np.array([list(m.damping_deviation) for m in msgs])
        out.health_dc_std = np.array([list(m.damping_deviation_std) for m in msgs])
    statuses: dict[str, list] = {}
    data_t = []
    for m in rows.get(DIAGNOSTICS, []):
        for s in m.status:
            name = pipeline_status_name(s.name)  # "/rotor1/gr_monitor: stability" as recorded -> "gr_monitor: stability"
            statuses.setdefault(name, []).append((_stamp_s(m.header), int(_level(s.level)), s.message))
            if name == diagnostics.STABILITY:
                out.stability_messages.append(s.message)
                values = {kv.key: kv.value for kv in s.values}
                data_t.append(float(values["data_stamp_s"]) if "data_stamp_s" in values else _stamp_s(m.header))
    out.stability_data_t = np.array(data_t)
    out.status = {name: (np.array([r[0] for r in v]), np.array([r[1] for r in v]), v[-1][2])
                  for name, v in statuses.items()}
    return out


def _level(level) -> int:
    """DiagnosticStatus.level decoded as an int (it is a ``byte``: may come back as bytes)."""
    if isinstance(level, (bytes, bytearray)):
        return level[0]
    return int(level)


def truth_rotor(series: BagSeries, index: int) -> Rotor | None:
    """The linearised rotor the simulator ran at truth sample ``index`` (None: unknown preset)."""
    if series.truth_preset not in PRESETS:
        return None
    base = preset(series.truth_preset).aged(series.truth_dk[index], 0.0)
    return base.replace(lag_damping=series.truth_damper_slope[index])


def true_max_multiplier(series: BagSeries, every_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Largest characteristic multiplier of the true (simulated) rotor, linearised at rest, by
    accurate Floquet integration, about every ``every_s`` of truth time. Returns ``(t, |mu|max)``."""
    if series.truth_t.size == 0 or series.truth_preset not in PRESETS:
        return np.zeros(0), np.zeros(0)
    picks, last = [], -np.inf
    for i, t in enumerate(series.truth_t):
        if t - last >= every_s:
            picks.append(i)
            last = t
    values = [max_multiplier(monodromy(truth_rotor(series, i), series.truth_omega[i])) for i in picks]
    return series.truth_t[picks], np.array(values)


def first_time(t: np.ndarray, condition: np.ndarray) -> float | None:
    """First ``t`` where ``condition`` holds (None if never)."""
    hits = np.flatnonzero(condition)
    return float(t[hits[0]]) if hits.size else None


def summarize(series: BagSeries, *, with_truth_floquet: bool = True, truth=None) -> dict:
    """A JSON-ready summary: margins, LCE range, identified aging, first WARN/ERROR, onset, lead time.

    ``truth``: :func:`true_max_multiplier` of the series when already computed (else computed
    here, unless ``with_truth_floquet`` is False).

    ``first_warn_s`` / ``first_error_s``: header stamp (publication time) of the first stability
    status at that level; ``first_*_data_s``: the data time behind it (what the monitor had
    seen; earlier by the monitor's backlog). ``true_onset_s``: first truth sample whose accurate
    largest multiplier is >= 1; ``lead_time_*`` = onset - first_* (positive: the alarm came first).
    """
    summary: dict = {"rotor_state_samples": int(series.state_count)}
    if series.state_t.size:
        summary["duration_s"] = float(series.state_t[-1] - series.state_t[0])
    for uncertain, d in sorted(series.margin.items()):
        summary[f"margin_{uncertain}"] = {
            "checks": int(d["t"].size),
            "first": float(d["margin"][0]), "final": float(d["margin"][-1]), "min": float(d["margin"].min()),
            "floquet_confirmed": int(d["confirmed"].sum()),
            "mean_compute_s": float(d["seconds"].mean()),
        }
    if series.lce_t.size:
        conv = series.lce_converged & np.isfinite(series.lce_largest)
        values = series.lce_largest[conv] if conv.any() else series.lce_largest
        summary["lce_largest_1_per_s"] = {"min": float(np.nanmin(values)), "max": float(np.nanmax(values)),
                                          "median": float(np.nanmedian(values)),
                                          "final": float(series.lce_largest[-1]),
                                          "final_regime": series.lce_regime[-1]}
    forecast = _first_forecast(series)
    if forecast:
        summary["forecast"] = forecast
    if series.health_t.size:
        summary["identified_final"] = {
            "stiffness_deviation": series.health_dk[-1].round(4).tolist(),
            "stiffness_deviation_std": series.health_dk_std[-1].round(4).tolist(),
            "damping_deviation": series.health_dc[-1].round(4).tolist(),
            "damping_deviation_std": series.health_dc_std[-1].round(4).tolist(),
        }
    if series.truth_t.size:
        summary["truth_final"] = {"stiffness_deviation": series.truth_dk[-1].round(4).tolist(),
                                  "damping_deviation": series.truth_dc[-1].round(4).tolist()}
    if diagnostics.STABILITY in series.status:
        t, level, last_message = series.status[diagnostics.STABILITY]
        summary["first_warn_s"] = first_time(t, level == diagnostics.WARN)
        summary["first_error_s"] = first_time(t, level == diagnostics.ERROR)
        summary["first_warn_data_s"] = first_time(series.stability_data_t, level == diagnostics.WARN)
        summary["first_error_data_s"] = first_time(series.stability_data_t, level == diagnostics.ERROR)
        # the last level while data came in: a recording ends with STALE once its input stops
        live = np.flatnonzero(level != diagnostics.STALE)
        last = int(live[-1]) if live.size else len(level) - 1
        summary["final_stability_level"] = diagnostics.LEVEL_NAMES.get(int(level[last]), str(level[last]))
        summary["final_stability_message"] = series.stability_messages[last] if series.stability_messages \
            else last_message
        summary["stale_at_end"] = bool(level[-1] == diagnostics.STALE)
    if with_truth_floquet and series.truth_t.size:
        t, mult = true_max_multiplier(series) if truth is None else truth
        if t.size:
            onset = first_time(t, mult >= 1.0)
            summary["true_onset_s"] = onset
            summary["true_max_multiplier_final"] = float(mult[-1])
            for key in ("first_warn_s", "first_error_s", "first_warn_data_s", "first_error_data_s"):
                if onset is not None and summary.get(key) is not None:
                    summary[key.replace("first_", "lead_time_")] = onset - summary[key]
            if forecast and onset is not None:
                forecast["true_remaining_s"] = onset - forecast["t_s"]
    return summary


def _first_forecast(series: BagSeries) -> dict | None:
    """The first finite forecast of any margin check: its data time ``t_s``, the set, and the
    predicted time to instability with its 1-sigma (s)."""
    best = None
    for uncertain, d in series.margin.items():
        finite = np.flatnonzero(np.isfinite(d["time_to_instability"]) & (d["time_to_instability"] > 0.0))
        if finite.size and (best is None or d["t"][finite[0]] < best["t_s"]):
            i = finite[0]
            best = {"t_s": float(d["t"][i]), "uncertain": uncertain,
                    "time_to_instability_s": float(d["time_to_instability"][i]),
                    "time_to_instability_std_s": float(d["time_to_instability_std"][i])}
    return best


def format_summary(summary: dict) -> str:
    """The summary as a few human-readable lines."""
    lines = []
    for key, value in summary.items():
        if isinstance(value, dict):
            inner = ", ".join(f"{k}={_fmt(v)}" for k, v in value.items())
            lines.append(f"{key}: {inner}")
        else:
            lines.append(f"{key}: {_fmt(value)}")
    return "\n".join(lines)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _clip_to_settled(ax, values, extra=None) -> None:
    """y limits around the 1st-99th percentile of ``values`` (and all of ``extra``), so that a
    start-up transient does not flatten the rest of the panel."""
    values = np.asarray(values, dtype=float)
    if extra is not None and np.size(extra):
        values = np.concatenate([values, np.ravel(extra)])
    values = values[np.isfinite(values)]
    if values.size < 2:
        return
    low, high = np.percentile(values, [1, 99])
    pad = max(0.1 * (high - low), 1e-3 * max(abs(low), abs(high), 1.0))
    ax.set_ylim(low - pad, high + pad)


def plot_report(series: BagSeries, path, title: str = "", truth=None) -> pathlib.Path:
    """Draw the report figure (PNG): lag and hub traces, largest LCE, margins, identified aging
    (with the truth overlaid when the bag has it), stability level. Returns the path.

    ``truth``: :func:`true_max_multiplier` of the series when already computed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(6, 1, figsize=(11, 15), sharex=True)
    ax_lag, ax_hub, ax_lce, ax_margin, ax_aging, ax_level = axes
    if series.state_t.size:
        for k in range(series.lag_angle.shape[1]):
            ax_lag.plot(series.state_t, np.rad2deg(series.lag_angle[:, k]), lw=0.5, label=f"blade {k + 1}")
        ax_lag.legend(loc="upper left", fontsize=7, ncol=4)
        ax_hub.plot(series.state_t, 1e3 * series.hub_displacement[:, 0], lw=0.5, label="x")
        ax_hub.plot(series.state_t, 1e3 * series.hub_displacement[:, 1], lw=0.5, label="y")
        ax_hub.legend(loc="upper left", fontsize=7)
    ax_lag.set_ylabel("lag angle (deg)")
    ax_hub.set_ylabel("hub (mm)")
    if series.lce_t.size:
        ax_lce.plot(series.lce_t, series.lce_largest, label="largest LCE (window)")
        conv = series.lce_converged
        ax_lce.plot(series.lce_t[conv], series.lce_largest[conv], ".", ms=2, label="converged")
    truth_t, truth_mult = true_max_multiplier(series) if truth is None else truth
    if truth_t.size:
        period = 2 * np.pi / np.interp(truth_t, series.truth_t, series.truth_omega)
        ax_lce.plot(truth_t, np.log(truth_mult) / period, "k--", lw=1, label="truth: log|mu|max / T")
    ax_lce.axhline(0.0, color="grey", lw=0.5)
    _clip_to_settled(ax_lce, series.lce_largest[series.lce_converged] if series.lce_converged.any()
                     else series.lce_largest, np.log(truth_mult) / period if truth_t.size else None)
    ax_lce.set_ylabel("LCE (1/s)")
    ax_lce.legend(loc="lower left", fontsize=7)
    for uncertain, d in sorted(series.margin.items()):
        ax_margin.plot(d["t"], 100 * d["margin"], "o-", ms=3, label=f"mu margin, {uncertain}")
    ax_margin.axhline(0.0, color="grey", lw=0.5)
    ax_margin.set_ylabel("margin (%)")
    if series.margin:
        ax_margin.legend(loc="upper right", fontsize=7)
    # forecast: the predicted time of instability (check time + time to instability), +- 1 sigma
    ax_onset = ax_margin.twinx()
    for uncertain, d in sorted(series.margin.items()):
        ok = np.isfinite(d["time_to_instability"]) & np.isfinite(d["time_to_instability_std"])
        if ok.any():
            ax_onset.errorbar(d["t"][ok], (d["t"] + d["time_to_instability"])[ok], yerr=d["time_to_instability_std"][ok],
                              fmt="s", ms=3, capsize=2, color="tab:purple", alpha=0.7,
                              label=f"forecast: unstable at ({uncertain})")
    if ax_onset.has_data():
        ax_onset.set_ylabel("predicted onset (s)", color="tab:purple")
        ax_onset.legend(loc="lower left", fontsize=7)
    if series.health_t.size:
        for k in range(series.health_dk.shape[1]):
            line, = ax_aging.plot(series.health_t, 100 * series.health_dk[:, k], label=f"dK blade {k + 1} (identified)")
            ax_aging.fill_between(series.health_t, 100 * (series.health_dk[:, k] - series.health_dk_std[:, k]),
                                  100 * (series.health_dk[:, k] + series.health_dk_std[:, k]),
                                  color=line.get_color(), alpha=0.2)
            ax_aging.plot(series.health_t, 100 * series.health_dc[:, k], ":", color=line.get_color(),
                          label=f"dC blade {k + 1} (identified)")
    if series.truth_t.size:
        for k in range(series.truth_dk.shape[1]):
            ax_aging.plot(series.truth_t, 100 * series.truth_dk[:, k], "k--", lw=0.8,
                          label="truth dK" if k == 0 else None)
            ax_aging.plot(series.truth_t, 100 * series.truth_dc[:, k], "k:", lw=0.8,
                          label="truth dC" if k == 0 else None)
    if series.health_t.size:  # the first windows hold little data: scale to the settled estimates
        settled = series.health_t >= series.health_t[0] + 0.25 * (series.health_t[-1] - series.health_t[0])
        _clip_to_settled(ax_aging, 100 * np.concatenate([series.health_dk[settled].ravel(),
                                                          series.health_dc[settled].ravel()]),
                         100 * np.concatenate([series.truth_dk.ravel(), series.truth_dc.ravel()])
                         if series.truth_t.size else None)
    ax_aging.set_ylabel("deviation (%)")
    ax_aging.legend(loc="upper left", fontsize=6, ncol=3)
    if diagnostics.STABILITY in series.status:
        t, level, _ = series.status[diagnostics.STABILITY]
        severity = np.array([{diagnostics.OK: 0, diagnostics.STALE: 1, diagnostics.WARN: 2, diagnostics.ERROR: 3}
                             .get(int(v), 1) for v in level])
        ax_level.step(t, severity, where="post", label="published (header stamp)")
        if series.stability_data_t.size == t.size:
            ax_level.step(series.stability_data_t, severity, "--", where="post", label="by data time")
        ax_level.legend(loc="upper left", fontsize=7)
    onset = first_time(truth_t, truth_mult >= 1.0) if truth_t.size else None
    if onset is not None:
        for ax in axes:
            ax.axvline(onset, color="red", lw=0.8, ls="--")
        ax_level.text(onset, 3.0, " true onset", color="red", fontsize=8, va="center")
    ax_level.set_yticks([0, 1, 2, 3], ["OK", "STALE", "WARN", "ERROR"])
    ax_level.set_ylabel("stability level")
    ax_level.set_xlabel("time (s)")
    fig.suptitle(title or "grstab report")
    fig.tight_layout()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path

