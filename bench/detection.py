"""Detection quality of the monitor at its defaults: alarm lead time, step detection, false alarms.

    . ros2_ws/env.sh && python bench/detection.py [--family quick|full] [--nominal-minutes 20] [--jobs 2] [--sensors typical]
    python bench/detection.py --sensors minimal --nominal-minutes 10 --explain "hammond1974 nominal" 5   # why it alarmed

Every scenario is simulated offline (:class:`grstab.simulate.RotorSimulator` with the simulator's
default excitation, noise and initial lag) and fed to the same :class:`grstab.pipeline.MonitorPipeline`
the node runs, at ``MonitorConfig()`` defaults, with the μ checks' latency modelled in data time
(:class:`grstab.scheduling.DataTimeExecutor`, real time: a check that takes 0.5 s of CPU delivers
its result 0.5 s of data later, as in the node). Levels are read once per second of data time, the
node's diagnostics rate.

- **Drifts**: stiffness (sanches2013 only: hammond1974 has no lag spring) and damping drifts from
  t = 10 s (``--drift-start``) at the rates ``RATES`` (relative per s), on one blade, two adjacent, two opposite,
  three and all four blades, in each sign that destabilises the rotor within a deviation of 1
  (stiffness) or down to -1 (damping); 3 noise seeds each. The true onset is where the accurate
  Floquet multiplier of the true aged rotor reaches 1 (bisection to 0.01 s). Drifts whose onset is
  more than ``MAX_ONSET_S`` after the start are left out (the table says how many).
- **Steps**: one blade's damper at -1, -0.8, -0.6 (``--step-values``) at t = 15 s, each blade, 3 seeds; the detection
  delay is from the step to the first stability or blade ERROR that names the stepped blade.
- **Saturated dampers**: hammond1974 with saturated dampers whose ``C_L`` (and ``chi_bar``) drift
  down at -2 %/s from t = 10 s, for ``LIMIT_CYCLE_S``: the linearised onset at 42 s, the dampers
  gone at 60 s; between the two the motion grows towards a limit cycle, after it diverges. On
  ideal sensors the identified dampers give the alarm before the onset; where the identification
  pauses (saturated dampers without a measured lag rate) only the measured growth can, after the
  onset; either way the level must read ERROR at the end (labelled "saturated dampers"; the kind
  is still ``limit_cycle``).
- **Nominal**: long runs of both presets, several seeds: every stability or blade WARN/ERROR is a
  false alarm (counted per hour of data).

``--sensors``: the simulator's sensor preset (docs/sensors.md; default ``ideal``, the simulator's
default noise) and the monitor at its defaults plus the settings that preset's instrumentation
asks for (:func:`grstab.sensors.monitor_settings`: on ``typical`` and ``minimal`` identification
from the lag angles, the anti-alias filter's delay compensated).

``--speed-hunting``, ``--speed-random``: every scenario's rotor speed varies (a governor's hunting,
a random variation: :class:`grstab.simulate.SpeedVariation`, docs/model.md); the true onsets stay
the constant-speed ones at the nominal speed, the variation's mean.

``--mismatch``: physics the monitor's model lacks (issue 27, docs/model.md), in the simulator
only (the monitor runs the preset rotor as always): ``airframe`` (an airframe roll mode coupling the
hub, :data:`AIRFRAME_MODE`), ``hardening`` (a hardening gear, :data:`GEAR_HARDENING_PER_M2`),
``gear-axes`` (gear axes turned from x/y by :data:`GEAR_AXIS_ANGLE_DEG`), ``coloured-noise`` (the
coloured, biased, quantised sensors of bench/coloured_noise.py). The true onsets are the Floquet
onsets of the *richer* model: the rotor on that airframe, linearised at rest.

Writes ``docs/detection.md`` (``docs/detection-<preset>.md`` for another preset, with ``-speed``
under a speed variation, ``-mismatch`` under a mismatch; tables, the machine noted) and ``out/bench/detection.json`` (the same
suffixes).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import itertools
import json
import math
import pathlib
import re
import sys
import time
from dataclasses import asdict, dataclass, replace

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from grstab import diagnostics, floquet  # noqa: E402
from grstab.aging import Constant, Drift, Step, blade_deviations  # noqa: E402
from grstab.model import Airframe, AirframeMode  # noqa: E402
from grstab.pipeline import MonitorConfig, MonitorPipeline, SampleBatch  # noqa: E402
from grstab.presets import preset  # noqa: E402
from grstab.scheduling import DataTimeExecutor  # noqa: E402
from grstab.sensors import PRESETS, coloured_sensors, monitor_settings  # noqa: E402
from grstab.simulate import (DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator,  # noqa: E402
                             SpeedProfile, SpeedVariation)
from grstab.systems.rotor import RotorSystem  # noqa: E402

RATES = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.02)  # relative per s: 0.05 to 2 %/s
QUICK_RATES = (0.0005, 0.0025, 0.01, 0.02)
BLADE_SETS = {"one": (0,), "two adjacent": (0, 1), "two opposite": (0, 2), "three": (0, 1, 2), "all": (0, 1, 2, 3)}
DRIFT_START_S = 10.0
STEP_AT_S = 15.0
STEP_VALUES = (-1.0, -0.8, -0.6)
MAX_ONSET_S = 400.0  # drifts whose onset is later than this after their start are not simulated
AFTER_ONSET_S = 5.0  # each run goes this far past the onset (an alarm later than the onset is a miss anyway)
LEVEL_PERIOD_S = 1.0  # levels are read at the node's diagnostics rate
SEEDS = (1, 2, 3)
LIMIT_CYCLE_S = 100.0  # 40 s with the dampers gone: the motion has grown to be seen on every preset

# The physics of --mismatch (module docstring)
AIRFRAME_MODE = AirframeMode(frequency_hz=3.0, damping_ratio=0.05, mass=300.0, direction=math.pi / 2)
# both axes: +0.2 % of gear stiffness at 1 mm, +0.8 % at 2 mm. A stiffer one is a triggered ground
# resonance on sanches2013 with the airframe mode: at 5e3 the hub jumps from 2-3 mm into a 10.5 mm
# limit cycle after 250 s (seed 2), at 2e4 into 5.4 mm within 20 s (bench/healthy_rotor.py --hardening)
GEAR_HARDENING_PER_M2 = 2e3
GEAR_AXIS_ANGLE_DEG = 15.0
MISMATCHES = ("airframe", "hardening", "gear-axes", "coloured-noise")


def airframe_of(mismatch) -> Airframe:
    """The simulated airframe of a set of :data:`MISMATCHES` (``Airframe()``: the model's own)."""
    return Airframe(gear_axis_angle=math.radians(GEAR_AXIS_ANGLE_DEG) if "gear-axes" in mismatch else 0.0,
                    gear_hardening=np.full(2, GEAR_HARDENING_PER_M2 if "hardening" in mismatch else 0.0),
                    modes=(AIRFRAME_MODE,) if "airframe" in mismatch else ())


@dataclass(frozen=True)
class Scenario:
    kind: str  # drift, step, limit_cycle, nominal
    preset: str
    parameter: str  # stiffness or damping ("" for nominal)
    blades: tuple[int, ...]
    value: float  # drift rate (1/s) or step value
    seed: int
    duration_s: float
    onset_s: float  # true onset (s), nan: none
    damper_law: str = "linear"
    cl_ratio: float = 1.0
    sensors: str = "ideal"  # sensor preset (grstab.sensors)
    speed_hunting: float = 0.0  # governor hunting, fraction of the speed (grstab.simulate.SpeedVariation)
    speed_hunting_hz: float = 0.3
    speed_random: float = 0.0  # random speed variation, RMS fraction (0.05-2 Hz)
    mismatch: tuple[str, ...] = ()  # physics the monitor's model lacks (MISMATCHES)
    drift_start_s: float = DRIFT_START_S  # data time a drift begins at (s; the monitor starts at 0)

    def speed(self, omega_nominal: float) -> SpeedProfile:
        """The scenario's rotor speed: the nominal, with its variation (seeded like the noise)."""
        return SpeedProfile(omega_nominal, variation=SpeedVariation(
            hunting_fraction=self.speed_hunting, hunting_hz=self.speed_hunting_hz, random_fraction=self.speed_random,
            seed=self.seed))

    @property
    def label(self) -> str:
        if self.kind == "nominal":
            return f"{self.preset} nominal"
        blades = "+".join(str(b + 1) for b in self.blades)
        if self.kind == "limit_cycle":
            return f"{self.preset} saturated dampers {self.value * 100:+g} %/s blades {blades}"
        if self.kind == "step":
            return f"{self.preset} {self.parameter} step {self.value:+g} blade {blades}"
        return f"{self.preset} {self.parameter} {self.value * 100:+g} %/s blades {blades}"


def rotor_of(name: str, damper_law: str = "linear", cl_ratio: float = 1.0):
    rotor = preset(name)
    return rotor.with_damper(damper_law, cl_ratio=cl_ratio) if damper_law != "linear" else rotor


def profiles(n: int, blades, make) -> tuple:
    return tuple(make() if k in blades else Constant(0.0) for k in range(n))


def aging_of(scn: Scenario, n: int):
    """(stiffness, damping) profiles of a scenario."""
    none = profiles(n, (), None)
    if scn.kind in ("drift", "limit_cycle"):
        drift = profiles(n, scn.blades, lambda: Drift(start=scn.drift_start_s, rate=scn.value))
    elif scn.kind == "step":
        drift = profiles(n, scn.blades, lambda: Step(time=STEP_AT_S, deviation=scn.value))
    else:
        return none, none
    return (drift, none) if scn.parameter == "stiffness" else (none, drift)


def max_multiplier(rotor, dk, dc, airframe: Airframe = Airframe()) -> float:
    """Largest Floquet multiplier modulus of the aged rotor on ``airframe``, at the nominal speed."""
    if airframe.adds_nothing:
        return float(floquet.max_multiplier(floquet.monodromy(rotor.aged(dk, dc), rotor.omega_nominal)))
    system = RotorSystem(rotor.aged(dk, dc), rotor.omega_nominal, airframe=airframe)
    return float(floquet.max_multiplier(floquet.system_monodromy(system)))


def true_onset(rotor, stiffness, damping, t_end: float, linearised_rotor=None, airframe: Airframe = Airframe()) -> float:
    """First time (s, to 0.01 s) the accurate Floquet multiplier of the true aged rotor on
    ``airframe`` reaches 1 (``linearised_rotor``: judge that one instead, e.g. the saturated
    damper's linearisation), nan when it stays below 1 up to ``t_end``. Aging is monotonic here,
    so bisection applies."""
    judged = rotor if linearised_rotor is None else linearised_rotor

    def unstable(t):
        return max_multiplier(judged, blade_deviations(stiffness, t), blade_deviations(damping, t), airframe) >= 1.0

    if not unstable(t_end):
        return math.nan
    lo, hi = 0.0, t_end
    if unstable(lo):
        return 0.0
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi


def onset_deviation(rotor, parameter: str, blades, sign: float, airframe: Airframe = Airframe()) -> float:
    """Smallest |d| in (0, 1] of ``parameter`` on ``blades`` in direction ``sign`` at which the
    rotor on ``airframe`` is unstable (to 1e-3), nan when it is stable over the whole range."""
    n = rotor.n_blades

    def unstable(d):
        dev = np.zeros(n)
        dev[list(blades)] = sign * d
        dk, dc = (dev, 0.0) if parameter == "stiffness" else (0.0, dev)
        return max_multiplier(rotor, dk, dc, airframe) >= 1.0

    grid = np.linspace(0.05, 1.0, 20)
    hits = [d for d in grid if unstable(d)]
    if not hits:
        return math.nan
    lo, hi = hits[0] - 0.05, hits[0]
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi


def drift_family(rates, airframe: Airframe = Airframe(),
                 drift_start_s: float = DRIFT_START_S) -> tuple[list[Scenario], list[str]]:
    """Drift scenarios with their true onsets (of the rotor on ``airframe``; the drifts beginning at
    ``drift_start_s``), and the combinations left out (and why)."""
    scenarios, left_out = [], []
    for name, parameters in (("sanches2013", ("stiffness", "damping")), ("hammond1974", ("damping",))):
        rotor = rotor_of(name)
        for parameter, (set_name, blades), sign in itertools.product(parameters, BLADE_SETS.items(), (1.0, -1.0)):
            d = onset_deviation(rotor, parameter, blades, sign, airframe)
            if math.isnan(d):
                left_out.append(f"{name} {parameter} {'+' if sign > 0 else '-'} on {set_name}: stable over the range")
                continue
            for rate in rates:
                reach_s = d / rate
                if reach_s > MAX_ONSET_S:
                    left_out.append(f"{name} {parameter} {sign * rate * 100:+g} %/s on {set_name}: onset "
                                    f"{reach_s:.0f} s after the start")
                    continue
                scn = Scenario("drift", name, parameter, blades, sign * rate, 0, 0.0, math.nan,
                               drift_start_s=drift_start_s)
                stiffness, damping = aging_of(scn, rotor.n_blades)
                onset = true_onset(rotor, stiffness, damping, drift_start_s + reach_s + 1.0, airframe=airframe)
                duration = onset + AFTER_ONSET_S
                scenarios += [replace(scn, seed=seed, duration_s=duration, onset_s=onset) for seed in SEEDS]
    return scenarios, left_out


def step_family(values=STEP_VALUES, airframe: Airframe = Airframe()) -> list[Scenario]:
    out = []
    for name in ("sanches2013", "hammond1974"):
        rotor = rotor_of(name)
        for value, blade in itertools.product(values, range(rotor.n_blades)):
            scn = Scenario("step", name, "damping", (blade,), value, 0, 0.0, math.nan)
            stiffness, damping = aging_of(scn, rotor.n_blades)
            onset = true_onset(rotor, stiffness, damping, STEP_AT_S + 1.0, airframe=airframe)
            out += [Scenario("step", name, "damping", (blade,), value, seed, STEP_AT_S + 10.0, onset)
                    for seed in SEEDS]
    return out


def limit_cycle_family(airframe: Airframe = Airframe()) -> list[Scenario]:
    rotor = rotor_of("hammond1974", "saturated", 1.0)
    scn = Scenario("limit_cycle", "hammond1974", "damping", (0, 1, 2, 3), -0.02, 0, 0.0, math.nan, "saturated", 1.0)
    stiffness, damping = aging_of(scn, rotor.n_blades)
    linear = rotor.with_damper("linear")  # the equilibrium's linearisation: slope C_L
    onset = true_onset(rotor, stiffness, damping, 60.0, linearised_rotor=linear, airframe=airframe)
    return [Scenario("limit_cycle", "hammond1974", "damping", (0, 1, 2, 3), -0.02, seed, LIMIT_CYCLE_S, onset,
                     "saturated", 1.0) for seed in SEEDS]


def nominal_family(minutes: float, seeds=SEEDS) -> list[Scenario]:
    return [Scenario("nominal", name, "", (), 0.0, seed, 60.0 * minutes, math.nan)
            for name in ("sanches2013", "hammond1974") for seed in seeds]


def merged_runs(runs: list, args) -> dict:
    """One run's saved results from several (``--from-json``): each later run's kinds of scenario
    replace the earlier runs' results of those kinds; the settings are the first run's, the wall
    time the sum."""
    out = None
    for saved in runs:
        if isinstance(saved, list):  # written before the run's settings were saved with it
            saved = {"family": args.family, "nominal_minutes": args.nominal_minutes, "wall_s": math.nan,
                     "left_out": drift_family(RATES if args.family == "full" else QUICK_RATES)[1], "results": saved}
        if out is None:
            out = dict(saved)
            continue
        for setting in ("sensors", "speed", "mismatch"):
            if saved.get(setting) != out.get(setting):
                raise SystemExit(f"--from-json: the runs differ in {setting} ({out.get(setting)} against "
                                 f"{saved.get(setting)}): summarise runs of one setting together")
        kinds = {r["kind"] for r in saved["results"]}
        out["results"] = [r for r in out["results"] if r["kind"] not in kinds] + saved["results"]
        out["wall_s"] = out["wall_s"] + saved["wall_s"]
    return out


def finished_in(logs) -> set[tuple[str, int]]:
    """(label, seed) of every scenario whose progress line is in one of the ``logs`` (texts)."""
    return {(m.group(3), int(m.group(4))) for log in logs for m in map(LOG_LINE.match, log.splitlines()) if m}


def first(times, levels, at_least) -> float:
    hit = [t for t, lvl in zip(times, levels) if diagnostics.combine([lvl, at_least]) == lvl and lvl != diagnostics.STALE]
    return hit[0] if hit else math.nan


def simulate(scn: Scenario, observe=None) -> dict:
    """Run one scenario through the pipeline; per second of data: the levels, the blade named,
    the forecast. ``observe(pipeline)``: called after each second of data (``--explain-estimates``)."""
    rotor = rotor_of(scn.preset, scn.damper_law, scn.cl_ratio)
    stiffness, damping = aging_of(scn, rotor.n_blades)
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    if "coloured-noise" in scn.mismatch:
        noise = {"sensors": coloured_sensors()}
    else:
        noise = {"noise_std": DEFAULT_NOISE_STD} if scn.sensors == "ideal" else {"sensors": scn.sensors}
    sim = RotorSimulator(rotor, 1e-3, speed=scn.speed(rotor.omega_nominal), stiffness_aging=stiffness,
                         damping_aging=damping, excitation=DEFAULT_EXCITATION, seed=scn.seed, initial_state=state0,
                         airframe=airframe_of(scn.mismatch), **noise)
    pipeline = None
    executor = DataTimeExecutor(lambda: pipeline.data_time)
    pipeline = MonitorPipeline(rotor, MonitorConfig(**monitor_settings(scn.sensors)), margin_executor=executor)
    chunk = int(round(LEVEL_PERIOD_S * 1000))
    rows = []
    wall = time.perf_counter()
    for _ in range(int(round(scn.duration_s / LEVEL_PERIOD_S))):
        s = sim.step(chunk)
        pipeline.ingest(SampleBatch.from_measured(s.time, s.measured_azimuth, s.measured_omega, s.measured))
        if observe is not None:
            observe(pipeline)
        statuses = pipeline.statuses()
        stability = statuses[0]
        values = dict(stability.values)
        blade_levels = [st.level for st in statuses[1:1 + rotor.n_blades]]
        worst = pipeline.named_blade()
        held = max(float(dict(st.values).get("finding_held_s", 0.0)) for st in statuses[1:1 + rotor.n_blades])
        rows.append((float(s.time[-1]), stability.level, blade_levels, worst,
                     float(values.get("time_to_instability_s", "inf")), stability.message, held,
                     float(np.abs(s.state[:, :2]).max())))  # the true hub displacement: a limit cycle shows
    return {"scenario": scn, "rows": rows, "seconds": time.perf_counter() - wall,
            "checks": pipeline.margin_checks, "reasons": dict(pipeline.margin_reasons), "changes": pipeline.changes}


def evaluate(run: dict) -> dict:
    scn: Scenario = run["scenario"]
    t = [r[0] for r in run["rows"]]
    stability = [r[1] for r in run["rows"]]
    blade_error = [max(r[2]) if r[2] else 0 for r in run["rows"]]
    out = {"label": scn.label, "kind": scn.kind, "preset": scn.preset, "seed": scn.seed, "onset_s": scn.onset_s,
           "drift_start_s": scn.drift_start_s,
           "first_warn_s": first(t, stability, diagnostics.WARN), "first_error_s": first(t, stability, diagnostics.ERROR),
           "seconds": run["seconds"], "data_s": scn.duration_s, "checks": run["checks"], "changes": run["changes"]}
    if scn.kind in ("drift", "limit_cycle"):
        for key in ("warn", "error"):
            out[f"lead_{key}_s"] = scn.onset_s - out[f"first_{key}_s"]
        err = out["first_error_s"]
        named = next((r[3] for r in run["rows"] if r[0] == err), 0) if math.isfinite(err) else 0
        out["named_blade"] = named
        out["named_ok"] = named - 1 in scn.blades
        out["final_level"] = diagnostics.LEVEL_NAMES[stability[-1]]  # dampers gone: ERROR to the end
        # forecast error at the first WARN: predicted against true remaining time
        warn = out["first_warn_s"]
        if math.isfinite(warn):
            predicted = next(r[4] for r in run["rows"] if r[0] == warn)
            out["forecast_at_warn_s"] = predicted
            out["true_remaining_at_warn_s"] = scn.onset_s - warn
    elif scn.kind == "step":
        blade = scn.blades[0]
        hit = [r[0] for r in run["rows"] if r[0] >= STEP_AT_S and
               (r[1] == diagnostics.ERROR or r[2][blade] == diagnostics.ERROR) and r[3] == blade + 1]
        out["detected_s"] = hit[0] - STEP_AT_S if hit else math.nan
        out["unstable"] = math.isfinite(scn.onset_s)
    else:
        alarms = 0
        previous = False
        settled = int(30 / LEVEL_PERIOD_S)
        alarmed = [r[1] in (diagnostics.WARN, diagnostics.ERROR) or any(lvl in (diagnostics.WARN, diagnostics.ERROR)
                                                                      for lvl in r[2]) for r in run["rows"]]
        for alarm in alarmed[settled:]:  # after the start-up transient of the first 30 s
            alarms += alarm and not previous
            previous = alarm
        out["false_alarms"] = alarms
        out["start_up_alarm_s"] = sum(alarmed[:settled]) * LEVEL_PERIOD_S  # shown apart: the initial lag decays
        out["hub_max_mm"] = 1e3 * max(r[7] for r in run["rows"])
        # how long the longest blade finding (WARN-level deviation, held or not yet) lasted: the
        # margin of blade_warn_hold_s
        out["longest_blade_finding_s"] = max((r[6] for r in run["rows"][int(30 / LEVEL_PERIOD_S):]), default=0.0)
        out["messages"] = sorted({r[5] for r in run["rows"] if r[1] in (diagnostics.WARN, diagnostics.ERROR)})[:5]
    return out


def _job(scn: Scenario) -> dict:
    return evaluate(simulate(scn))


def fmt(x, spec=".1f") -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def drift_rate(r: dict) -> float:
    """The drift rate (1/s) of a drift result, from its label."""
    return float(r["label"].split()[2]) / 100.0


def marginal(r: dict) -> bool:
    """A drift whose onset needs the property (nearly) gone: the rotor without those dampers is
    only neutrally stable (its undamped mode on the unit circle), not in ground resonance."""
    return abs(drift_rate(r)) * (r["onset_s"] - r.get("drift_start_s", DRIFT_START_S)) >= 0.99


def speed_text(hunting: float, hunting_hz: float, random: float) -> str:
    """The rotor-speed variation in words ('' for a constant speed)."""
    parts = ([f"+-{hunting * 100:g} % hunting at {hunting_hz:g} Hz"] if hunting else []) + \
        ([f"a random variation of {random * 100:g} % RMS (0.05-2 Hz)"] if random else [])
    if not parts:
        return ""
    return (f"; the rotor speed varying ({' and '.join(parts)}, [model.md](model.md); the true onsets are the "
            "constant-speed Floquet onsets at the nominal speed, the variation's mean)")


def speed_flags(speed_args: dict) -> list[str]:
    """The command-line flags of a run's speed variation (those not at their defaults)."""
    return [f"--{name.replace('_', '-')}={value:g}" for name, value in speed_args.items()
            if value != Scenario.__dataclass_fields__[name].default]


def mismatch_text(mismatch) -> str:
    """The physics of ``--mismatch`` in words, for a summary's header ('' for none)."""
    words = {"airframe": f"an airframe mode ({AIRFRAME_MODE.frequency_hz:g} Hz, damping ratio "
                         f"{AIRFRAME_MODE.damping_ratio:g}, {AIRFRAME_MODE.mass:g} kg, along y)",
             "hardening": f"a hardening gear ({GEAR_HARDENING_PER_M2:g} 1/m^2)",
             "gear-axes": f"gear axes turned by {GEAR_AXIS_ANGLE_DEG:g} deg",
             "coloured-noise": "coloured, biased, quantised sensors ([coloured-noise.md](coloured-noise.md))"}
    if not mismatch:
        return ""
    return ("; physics the monitor's model lacks, in the simulator only: " + ", ".join(words[m] for m in mismatch)
            + " (the true onsets: Floquet of the rotor on that airframe)")


def setting_text(sensors: str, speed: str = "") -> str:
    """What the monitor and the simulator ran with, for a summary's header (``speed``: :func:`speed_text`)."""
    if sensors == "ideal":
        return "`MonitorConfig()` defaults (what `ros2 run` gets) on the simulator's default excitation and noise" + speed
    extra = ", ".join(f"`{k}: {v:g}`" if isinstance(v, float) else f"`{k}: {v}`" for k, v in monitor_settings(sensors).items())
    return (f"`MonitorConfig()` defaults with what the `{sensors}` sensors ask for ({extra}: "
            f"[sensors.md](sensors.md)) on the simulator's default excitation, measured by the `{sensors}` sensor preset"
            + speed)


def summarise(results: list[dict], left_out: list[str], args, wall_s: float, sensors: str = "ideal",
              speed: str = "") -> str:
    all_drifts = [r for r in results if r["kind"] == "drift"]
    drifts = [r for r in all_drifts if not marginal(r)]
    left_out = left_out + [f"{r['label']} seed {r['seed']}: marginal (onset only with the property gone; "
                           f"simulated, not counted)" for r in all_drifts if marginal(r)]
    slow = [r for r in drifts if abs(drift_rate(r)) <= 0.01]
    before = [r for r in slow if math.isfinite(r["first_error_s"]) and r["first_error_s"] < r["onset_s"]]
    warn10 = [r for r in slow if math.isfinite(r["first_warn_s"]) and r["onset_s"] - r["first_warn_s"] >= 10.0]
    feasible = [r for r in slow if r["onset_s"] - r.get("drift_start_s", DRIFT_START_S) >= 20.0]
    warn10_feasible = [r for r in feasible if math.isfinite(r["first_warn_s"]) and r["onset_s"] - r["first_warn_s"] >= 10.0]
    leads = [r["lead_error_s"] for r in slow if math.isfinite(r["first_error_s"])]
    steps = [r for r in results if r["kind"] == "step"]
    cycles = [r for r in results if r["kind"] == "limit_cycle"]
    lost = [r for r in steps if r["label"].split()[3] == "-1"]
    nominal = [r for r in results if r["kind"] == "nominal"]
    hours = sum(r["data_s"] for r in nominal) / 3600.0
    false = sum(r["false_alarms"] for r in nominal)
    lines = [
        "# Detection quality at the defaults" + ("" if sensors == "ideal" else f", `{sensors}` sensors"),
        "",
        "Generated by `python bench/detection.py " + " ".join(args) + "`"
        + (" (part of `make bench`)" if sensors == "ideal" else "") + "; "
        f"{machine_info()}; {fmt(wall_s / 60)} min of wall time. Every scenario runs the monitor pipeline at "
        + setting_text(sensors, speed) + ", with the "
        "μ checks' latency modelled in data time (a check's CPU time: the node's μ worker on a core of its own); levels are read once per second of data, as the node publishes "
        "them. The onset is the accurate Floquet onset of the true aged rotor. How the level is decided: "
        "[gr_monitor.md](gr_monitor.md#how-the-stability-level-is-decided).",
        "",
        "## Summary",
        "",
        "| target | result |",
        "|---|---|",
        f"| ERROR before the onset, drifts up to 1 %/s | {len(before)} of {len(slow)} ({100 * len(before) / max(len(slow), 1):.0f} %) |",
        f"| WARN at least 10 s before the onset, drifts up to 1 %/s | {len(warn10)} of {len(slow)} "
        f"({100 * len(warn10) / max(len(slow), 1):.0f} %); where the onset comes at least 20 s after the drift "
        f"starts: {len(warn10_feasible)} of {len(feasible)} ({100 * len(warn10_feasible) / max(len(feasible), 1):.0f} %) |",
        f"| ERROR lead (drifts up to 1 %/s): median, worst | {fmt(float(np.median(leads)) if leads else math.nan)} s, "
        f"{fmt(min(leads) if leads else math.nan)} s |",
        f"| lost damper (step to -1), ERROR naming the blade: median, worst delay | "
        f"{fmt(float(np.nanmedian([r['detected_s'] for r in lost])) if lost else math.nan, '.2f')} s, "
        f"{fmt(max(r['detected_s'] for r in lost) if lost else math.nan, '.2f')} s "
        f"({sum(math.isfinite(r['detected_s']) for r in lost)} of {len(lost)} detected within the run) |",
        f"| false alarms in nominal data (stability or blade WARN/ERROR) | "
        + (f"{false} in {hours:.2f} h ({false / hours:.2f} per hour) |" if nominal else "not in this run |"),
        f"| saturated dampers fading (gone at 60 s): first alarm after the onset, worst; ERROR at the end | "
        f"{fmt(max((-r['lead_warn_s'] for r in cycles), default=math.nan))} s; "
        f"{sum(r.get('final_level') == 'ERROR' for r in cycles)} of {len(cycles)} |",
        "",
        "## Drifts",
        "",
        "Per scenario (seeds pooled: the worst lead of the seeds). Lead = onset − first alarm (positive: the alarm "
        "came first); the forecast column is the predicted time to instability at the first WARN against the true "
        "remaining time. The μ margin is the smallest change of *every* blade's parameter (inf-norm) that "
        "destabilises the rotor, so for a drift on fewer than all blades it runs out long before the drift's own "
        "onset: those WARN/ERRORs come early by design (the margin says how little more aging, on any blade, "
        "would do it).",
        "",
        "| scenario | onset s | WARN lead s | ERROR lead s | blade named at ERROR | forecast at WARN s (true) |",
        "|---|---|---|---|---|---|",
    ]
    by_label = {}
    for r in drifts:
        by_label.setdefault(r["label"], []).append(r)
    for label, rs in by_label.items():
        lw = min((r["lead_warn_s"] for r in rs), key=lambda v: v if math.isfinite(v) else -math.inf)
        le = min((r["lead_error_s"] for r in rs), key=lambda v: v if math.isfinite(v) else -math.inf)
        named = ", ".join(sorted({str(r["named_blade"]) for r in rs if r.get("named_blade")})) or "–"
        fc = rs[0]
        lines.append(f"| {label} | {fmt(rs[0]['onset_s'])} | {fmt(lw)} | {fmt(le)} | {named} | "
                     f"{fmt(fc.get('forecast_at_warn_s', math.nan))} ({fmt(fc.get('true_remaining_at_warn_s', math.nan))}) |")
    lines += ["", "## Saturated dampers fading", "", f"{LIMIT_CYCLE_S:g} s runs, the dampers gone at 60 s; times of "
              "data, s (a negative lead: after the linearised onset).", "", "| scenario | seed | onset s | WARN lead s | ERROR lead s | level at the end |",
              "|---|---|---|---|---|---|"]
    lines += [f"| {r['label']} | {r['seed']} | {fmt(r['onset_s'])} | {fmt(r['lead_warn_s'])} | {fmt(r['lead_error_s'])} | "
              f"{r.get('final_level', '–')} |" for r in cycles]
    lines += ["", "## Steps", "", "Delay from the step (t = 15 s) to the first stability or blade ERROR that names "
              "the stepped blade; worst of the seeds.", "",
              "| scenario | rotor unstable after the step | delay s |", "|---|---|---|"]
    by_label = {}
    for r in steps:
        by_label.setdefault(r["label"], []).append(r)
    for label, rs in by_label.items():
        delays = [r["detected_s"] for r in rs]
        lines.append(f"| {label} | {'yes' if rs[0]['unstable'] else 'no'} | "
                     f"{fmt(max(delays) if all(math.isfinite(d) for d in delays) else math.nan, '.2f')} |")
    lines += ["", "## Nominal runs", "", "Longest blade finding: the longest a blade's deviation stayed beyond "
              "`blade_sigma` and `blade_deviation_warn` without a break (a blade WARN needs `blade_warn_hold_s` of it).",
              " Start-up alarm s: alarm status-seconds in the first 30 s (not counted as false alarms: the initial "
              "lag decays then). Hub max: the true hub displacement's largest, mm (a limit cycle would show here).",
              "", "| preset | seed | hours | false alarms | start-up alarm s | hub max mm | longest blade finding s | "
              "messages |", "|---|---|---|---|---|---|---|---|"]
    for r in nominal:
        lines.append(f"| {r['preset']} | {r['seed']} | {r['data_s'] / 3600:.2f} | {r['false_alarms']} | "
                     f"{fmt(r.get('start_up_alarm_s'), '.0f')} | {fmt(r.get('hub_max_mm'), '.2f')} | "
                     f"{fmt(r.get('longest_blade_finding_s'))} | {'; '.join(r['messages']) or '–'} |")
    if left_out:
        lines += ["", "## Left out", "", f"{len(left_out)} combinations:", ""] + [f"- {x}" for x in left_out]
    return "\n".join(lines) + "\n"


LOG_LINE = re.compile(r"^\[(\d+)/(\d+)\] (.+) seed (\d+): warn (\S+) error (\S+) onset (\S+) \((\d+) s\)$")


def summarise_log(log: str, args) -> str:
    """A shorter summary from the progress lines of a run that did not finish, with its
    continuations (``--skip-done``) appended (first alarms only: the lines do not carry the named
    blade, the forecast or later alarm episodes)."""
    value = lambda text: math.nan if text == "–" else float(text)  # noqa: E731
    rows = [m.groups() for m in map(LOG_LINE.match, log.splitlines()) if m]
    # each run's progress: how many of its scenarios it finished (a run starts "N scenarios, ...")
    runs = [[int(m.group(1)), 0] for m in re.finditer(r"^(\d+) scenarios, ", log, re.MULTILINE)] or [[0, 0]]
    run = -1
    for line in log.splitlines():
        run += bool(re.match(r"^\d+ scenarios, ", line))
        runs[max(run, 0)][1] += bool(LOG_LINE.match(line))
    progress = "; ".join(f"{done} of {total}" for total, done in runs)
    nominal = [r for r in rows if "nominal" in r[2]]
    steps = [r for r in rows if " step " in r[2]]
    # limit cycles (their own label since 2026-12-20; before, the drift's) have a table of their own in a full run
    drifts = [r for r in rows if r not in nominal and r not in steps and " saturated dampers " not in r[2]]
    sensors = "" if args.sensors == "ideal" else f" --sensors {args.sensors}"
    lines = ["# Detection quality at the defaults (partial run)" + ("" if not sensors else f", `{args.sensors}` sensors"), "",
             f"From the progress lines of `python bench/detection.py --family {args.family} --nominal-minutes "
             f"{args.nominal_minutes:g}{sensors}` and its continuations (`--skip-done`; summarised with `--from-log`): "
             f"scenarios finished per run {progress} (the longest come first), only these are in the tables; "
             f"{machine_info()}. "
             "Everything else as in the full benchmark: the monitor pipeline at "
             + setting_text(args.sensors) + ", μ checks' latency modelled in data time, levels read once "
             "per second of data, the onset from the accurate Floquet multiplier of the true aged rotor. How the "
             "level is decided: [gr_monitor.md](gr_monitor.md#how-the-stability-level-is-decided).", "",
             "## Nominal runs", "", "| run | data | first WARN s | first ERROR s |", "|---|---|---|---|"]
    for r in nominal:
        lines.append(f"| {r[2]}, seed {r[3]} | {args.nominal_minutes:g} min | {r[4]} | {r[5]} |")
    hours = len(nominal) * args.nominal_minutes / 60.0
    alarmed = sum(1 for r in nominal if r[4] != "–" or r[5] != "–")
    lines += ["", f"{alarmed} of {len(nominal)} runs ({hours:.1f} h of data) had a stability alarm (the lines show "
              "the first only).", "", "## Drifts (and the limit-cycle runs)", "",
              "Lead = onset − first alarm (positive: the alarm came first). The μ margin is the smallest change of "
              "*every* blade's parameter (inf-norm) that destabilises the rotor, so for a drift on fewer than all "
              "blades it runs out long before the drift's own onset: those alarms come early by design.", "",
              "| scenario | seed | onset s | WARN lead s | ERROR lead s |", "|---|---|---|---|---|"]
    counted = []
    for r in drifts:
        onset, warn, error = value(r[6]), value(r[4]), value(r[5])
        rate = abs(float(r[2].split()[2])) / 100.0
        marginal_onset = rate * (onset - DRIFT_START_S) >= 0.99
        warn = min(warn, error) if math.isfinite(error) else warn
        lines.append(f"| {r[2]}{' (onset only with the property gone: not counted)' if marginal_onset else ''} | "
                     f"{r[3]} | {fmt(onset)} | {fmt(onset - warn)} | {fmt(onset - error)} |")
        if not marginal_onset and rate <= 0.01:
            counted.append((onset, warn, error))
    before = sum(1 for onset, _, error in counted if math.isfinite(error) and error < onset)
    warned = sum(1 for onset, warn, _ in counted if math.isfinite(warn) and onset - warn >= 10.0)
    leads = [onset - error for onset, _, error in counted if math.isfinite(error)]
    lead_text = (f"; ERROR lead median {fmt(float(np.median(leads)))} s, worst {fmt(min(leads))} s" if leads else "")
    lines += ["", f"Drifts up to 1 %/s in this part: ERROR before the onset in {before} of {len(counted)}; WARN at "
              f"least 10 s before it in {warned} of {len(counted)}{lead_text}.", "", "## Steps", "",
              "Delay from the step (t = 15 s) to the first stability ERROR.", "",
              "| scenario | seed | delay s |", "|---|---|---|"]
    for r in steps:
        lines.append(f"| {r[2]} | {r[3]} | {fmt(value(r[5]) - STEP_AT_S, '.2f')} |")
    return "\n".join(lines) + "\n"


def explain_estimates(scn: Scenario):
    """An observer for :func:`simulate` that prints, per second of data, what the level was made
    from: the scenario's parameter identified on its blades (deviation and rate, each +- its
    sigma), the first-order margins, the last check's margins and whether its hub model had the
    airframe mode."""
    blades = list(scn.blades) or [0]

    def observe(pipeline) -> None:
        found = pipeline.identified
        if scn.parameter == "stiffness":
            value, std, rate, rate_std = (found.stiffness_deviation, found.stiffness_std, found.stiffness_rate,
                                          found.stiffness_rate_std)
        else:
            value, std, rate, rate_std = (found.damping_deviation, found.damping_std, found.damping_rate,
                                          found.damping_rate_std)
        identified = ", ".join(f"blade {k + 1} {value[k]:+.3f} +- {std[k]:.3f} (rate {rate[k]:+.4f} +- {rate_std[k]:.4f} 1/s)"
                               for k in blades)
        first_order = ", ".join(f"{name} {f.margin:.3f}" for name, f in pipeline.forecasts.items())
        checked = ", ".join(f"{name} {r.result.margin:.3f}" for name, r in pipeline.latest_margins.items())
        mode = pipeline.mode_fit
        hub = "no order test yet" if mode is None else (
            f"mode {mode.frequency_hz:.2f} Hz, damping ratio {mode.damping_ratio:.3f} +- {mode.damping_ratio_std:.3f}"
            if mode.found else "no mode")
        print(f"{pipeline.data_time:.0f} s: {scn.parameter or 'damping'} {identified}; first-order margins "
              f"{first_order or '-'}; last check {checked or '-'} ({hub})", flush=True)

    return observe


def explain(args) -> int:
    """``--explain``: one scenario's non-OK seconds with the stability message (why it alarmed)."""
    label, seed = args.explain[0], int(args.explain[1])
    airframe = airframe_of(args.mismatch)
    family = nominal_family(args.nominal_minutes, (seed,)) + limit_cycle_family(airframe) + step_family(airframe=airframe)
    found = [s for s in family if s.label == label and s.seed == seed]
    if not found:  # the drifts last: their onsets take a Floquet bisection each
        found = [s for s in drift_family(RATES, airframe, args.drift_start)[0] if s.label == label and s.seed == seed]
    if not found:
        print(f"--explain: no scenario {label!r} with seed {seed}", file=sys.stderr)
        return 2
    scn = replace(found[0], sensors=args.sensors, mismatch=tuple(args.mismatch), speed_hunting=args.speed_hunting,
                  speed_hunting_hz=args.speed_hunting_hz, speed_random=args.speed_random)
    run = simulate(scn, explain_estimates(scn) if args.explain_estimates else None)
    for t, level, blades, _, _, message, *_ in run["rows"]:
        if level not in (diagnostics.OK, diagnostics.STALE):
            print(f"{t:.0f} s {diagnostics.LEVEL_NAMES[level]} (blade levels {blades}): {message}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--family", choices=("quick", "full"), default="quick",
                        help="quick: rates 0.05, 0.25, 1, 2 %%/s, seed 1 for the drifts; full: every rate and seed")
    parser.add_argument("--nominal-minutes", type=float, default=20.0, help="length of each nominal run (6 runs)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", nargs="+", choices=("drift", "step", "limit_cycle", "nominal"), default=None,
                        help="run only these kinds of scenario (the summary then has only their rows)")
    parser.add_argument("--sensors", default="ideal", choices=sorted(PRESETS), help="sensor preset (docs/sensors.md)")
    parser.add_argument("--output", default="", help="default docs/detection.md (docs/detection-<preset>.md for "
                        "another preset than ideal)")
    parser.add_argument("--from-json", nargs="+", default=[], help="only summarise the results of earlier runs "
                        "(out/bench/detection.json) again; of several, a later run's kinds of scenario replace "
                        "the earlier runs' results of those kinds (e.g. a re-run of --only limit_cycle)")
    parser.add_argument("--from-log", nargs="+", default=[], help="summarise the per-scenario lines of runs' logs "
                        "(a run stopped before its end: the scenarios it finished; its continuation with --skip-done)")
    parser.add_argument("--skip-done", nargs="+", default=[], help="leave out the scenarios these logs' progress "
                        "lines hold (to finish a stopped run)")
    parser.add_argument("--explain", nargs=2, metavar=("LABEL", "SEED"), default=None,
                        help="run one scenario (its label as in the progress lines, e.g. 'hammond1974 nominal') and "
                        "print every second whose stability level is not OK, with its message")
    parser.add_argument("--rates", nargs="+", type=float, default=[],
                        help="only the drifts of these of the family's rates (relative per s, e.g. 0.01 0.02)")
    parser.add_argument("--nominal-seeds", nargs="+", type=int, default=list(SEEDS),
                        help="noise seeds of the nominal runs (new seeds add hours of nominal data)")
    parser.add_argument("--speed-hunting", type=float, default=0.0, metavar="FRACTION",
                        help="the rotor speed hunts by this fraction (0.0075: +-0.75 %%) in every scenario")
    parser.add_argument("--speed-hunting-hz", type=float, default=0.3, help="the hunting's frequency, Hz")
    parser.add_argument("--speed-random", type=float, default=0.0, metavar="FRACTION",
                        help="random speed variation of this RMS fraction (0.05-2 Hz) in every scenario")
    parser.add_argument("--explain-estimates", action="store_true",
                        help="with --explain: print per second what the level was made from (the scenario's "
                        "identified deviations and rates, the margins, the hub model)")
    parser.add_argument("--drift-start", type=float, default=DRIFT_START_S, metavar="S",
                        help="data time the drifts begin at, s (the monitor starts at 0; later: in steady operation, "
                        "e.g. once the order test has found an airframe mode)")
    parser.add_argument("--step-values", nargs="+", type=float, default=list(STEP_VALUES),
                        help="the damper steps' values (relative; -1: the damper lost)")
    parser.add_argument("--mismatch", nargs="+", choices=MISMATCHES, default=[],
                        help="physics the monitor's model lacks, in the simulator of every scenario")
    args = parser.parse_args(argv)
    if args.explain_estimates and not args.explain:
        parser.error("--explain-estimates: only with --explain LABEL SEED (it prints one scenario's estimates)")
    if not args.drift_start >= 0.0:
        parser.error(f"--drift-start: must be >= 0 s (the monitor starts at 0), got {args.drift_start}")
    if "coloured-noise" in args.mismatch and args.sensors != "ideal":
        parser.error("--mismatch coloured-noise brings its own sensors: leave out --sensors")
    args.mismatch = [m for m in MISMATCHES if m in args.mismatch]  # one order: one file name per set
    speed_args = dict(speed_hunting=args.speed_hunting, speed_hunting_hz=args.speed_hunting_hz,
                      speed_random=args.speed_random)
    speed = speed_text(args.speed_hunting, args.speed_hunting_hz, args.speed_random) + mismatch_text(args.mismatch)
    suffix = (("" if args.sensors == "ideal" else f"-{args.sensors}") + ("-speed" if args.speed_hunting or args.speed_random else "")
              + ("-mismatch-" + "-".join(args.mismatch) if args.mismatch else ""))
    args.output = args.output or str(ROOT / "docs" / f"detection{suffix}.md")
    start = time.perf_counter()
    if args.from_log:
        text = summarise_log("\n".join(pathlib.Path(log).read_text() for log in args.from_log), args)
        pathlib.Path(args.output).write_text(text)
        print(text)
        return 0
    if args.from_json:
        saved = merged_runs([json.loads(pathlib.Path(path).read_text()) for path in args.from_json], args)
        sensors = saved.get("sensors", "ideal")
        flags = ["--family", saved["family"], "--nominal-minutes", f"{saved['nominal_minutes']:g}"]
        flags += ["--sensors", sensors] if sensors != "ideal" else []
        speed_args = saved.get("speed", {})
        flags += speed_flags(speed_args)
        mismatch = saved.get("mismatch", [])
        flags += ["--mismatch", *mismatch] if mismatch else []
        speed = speed_text(speed_args.get("speed_hunting", 0.0), speed_args.get("speed_hunting_hz", 0.3),
                           speed_args.get("speed_random", 0.0)) + mismatch_text(mismatch)
        text = summarise(saved["results"], saved["left_out"], flags, saved["wall_s"], sensors, speed)
        pathlib.Path(args.output).write_text(text)
        print(text)
        return 0
    if args.explain:
        return explain(args)
    rates = RATES if args.family == "full" else QUICK_RATES
    if args.rates:  # a subset of the family's rates (the fast drifts, whose trends bend inside the rate window)
        rates = tuple(r for r in rates if any(math.isclose(r, wanted) for wanted in args.rates))
    airframe = airframe_of(args.mismatch)
    wanted = set(args.only or ("drift", "step", "limit_cycle", "nominal"))  # onsets only for what runs
    drifts, left_out = drift_family(rates, airframe, args.drift_start) if "drift" in wanted else ([], [])
    if args.family == "quick":
        drifts = [s for s in drifts if s.seed == SEEDS[0]]
    scenarios = (drifts + (step_family(tuple(args.step_values), airframe) if "step" in wanted else [])
                 + (limit_cycle_family(airframe) if "limit_cycle" in wanted else [])
                 + nominal_family(args.nominal_minutes, args.nominal_seeds))
    done = finished_in(pathlib.Path(log).read_text() for log in args.skip_done)
    scenarios = [replace(s, sensors=args.sensors, mismatch=tuple(args.mismatch), **speed_args) for s in scenarios
                 if (args.only is None or s.kind in args.only) and (s.label, s.seed) not in done]
    scenarios.sort(key=lambda s: -s.duration_s)  # longest first: the pool finishes together
    print(f"{len(scenarios)} scenarios, {sum(s.duration_s for s in scenarios) / 3600:.2f} h of data", flush=True)
    results = []
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        for i, result in enumerate(pool.map(_job, scenarios), 1):
            results.append(result)
            print(f"[{i}/{len(scenarios)}] {result['label']} seed {result['seed']}: warn {fmt(result['first_warn_s'])} "
                  f"error {fmt(result['first_error_s'])} onset {fmt(result['onset_s'])} ({result['seconds']:.0f} s)",
                  flush=True)
    flags = ["--family", args.family, "--nominal-minutes", f"{args.nominal_minutes:g}"]
    flags += ["--sensors", args.sensors] if args.sensors != "ideal" else []
    flags += ["--only", *args.only] if args.only else []
    flags += ["--rates", *map(str, args.rates)] if args.rates else []
    flags += ["--nominal-seeds", *map(str, args.nominal_seeds)] if tuple(args.nominal_seeds) != SEEDS else []
    flags += ["--step-values", *map(str, args.step_values)] if tuple(args.step_values) != STEP_VALUES else []
    flags += ["--drift-start", f"{args.drift_start:g}"] if args.drift_start != DRIFT_START_S else []
    flags += speed_flags(speed_args)
    flags += ["--mismatch", *args.mismatch] if args.mismatch else []
    wall_s = time.perf_counter() - start
    out = ROOT / "out" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    (out / f"detection{suffix}.json").write_text(json.dumps(
        {"family": args.family, "nominal_minutes": args.nominal_minutes, "sensors": args.sensors, "wall_s": wall_s,
         "speed": speed_args, "mismatch": args.mismatch, "left_out": left_out, "results": results}, indent=1, default=str))
    text = summarise(results, left_out, flags, wall_s, args.sensors, speed)
    pathlib.Path(args.output).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
