"""The monitor on healthy rotors whose speed varies: hunting, random variation, a run-up.

    . ros2_ws/env.sh && python bench/speed_variation.py [--seconds 60] [--jobs 2]

Each scenario is a healthy rotor (no aging) simulated offline with the simulator's default
excitation and noise (:class:`grstab.simulate.RotorSimulator`, the speed from
:class:`grstab.simulate.SpeedProfile`) and fed to :class:`grstab.pipeline.MonitorPipeline` at its
defaults, the μ checks' latency modelled in data time, levels read once per second of data (the
node's diagnostics rate). The truth is "healthy": every WARN or ERROR second after the 12 s
warm-up is counted, and each identified deviation is compared with its published 1-sigma (the
truth is 0). A run-up to the nominal speed passes speeds where the constant-speed rotor is unstable
(sanches2013 is unstable at a constant 99 % of its speed): alarms there are what the monitor should
say, and the table shows how long after the ramp's end the level stays up.

Writes ``docs/speed-variation.md`` (the table, the machine noted) and prints it.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import pathlib
import sys
import time
from dataclasses import dataclass

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from grstab import diagnostics  # noqa: E402
from grstab.pipeline import MonitorConfig, MonitorPipeline, SampleBatch  # noqa: E402
from grstab.presets import preset  # noqa: E402
from grstab.scheduling import DataTimeExecutor  # noqa: E402
from grstab.sensors import monitor_settings  # noqa: E402
from grstab.simulate import (DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator,  # noqa: E402
                             SpeedProfile, SpeedVariation)

WARM_UP_S = 12.0  # the identification window and the first μ check
RUNUP_START_S, RUNUP_S = 5.0, 15.0


@dataclass(frozen=True)
class Case:
    label: str
    preset: str = "sanches2013"
    variation: SpeedVariation = SpeedVariation()
    runup_from: float = 1.0  # fraction of the nominal speed the run-up starts from (1: none)
    sensors: str = "ideal"


CASES = (
    Case("constant speed"),
    Case("hunting +-0.75 % at 0.3 Hz", variation=SpeedVariation(hunting_fraction=0.0075, hunting_hz=0.3)),
    Case("hunting +-1 % at 0.1 Hz", variation=SpeedVariation(hunting_fraction=0.01, hunting_hz=0.1)),
    Case("hunting +-1 % at 1 Hz", variation=SpeedVariation(hunting_fraction=0.01, hunting_hz=1.0)),
    Case("random 0.5 % RMS, 0.05-2 Hz", variation=SpeedVariation(random_fraction=0.005, seed=7)),
    Case("hunting +-2 % at 0.3 Hz", variation=SpeedVariation(hunting_fraction=0.02, hunting_hz=0.3)),
    Case(f"run-up from 70 % over {RUNUP_S:g} s at {RUNUP_START_S:g} s", runup_from=0.7),
    Case("hunting +-1 % at 0.3 Hz", preset="hammond1974", variation=SpeedVariation(hunting_fraction=0.01, hunting_hz=0.3)),
    Case("hunting +-0.75 % at 0.3 Hz, typical sensors (once-per-rev speed)", sensors="typical",
         variation=SpeedVariation(hunting_fraction=0.0075, hunting_hz=0.3)),
)


def run(case: Case, seconds: float) -> dict:
    rotor = preset(case.preset)
    w0 = rotor.omega_nominal
    speed = SpeedProfile(w0 * case.runup_from, w0, ramp_start=RUNUP_START_S, ramp_duration=RUNUP_S,
                         variation=case.variation) if case.runup_from != 1.0 else SpeedProfile(w0, variation=case.variation)
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    noise = {"noise_std": DEFAULT_NOISE_STD} if case.sensors == "ideal" else {"sensors": case.sensors}
    sim = RotorSimulator(rotor, 1e-3, speed=speed, excitation=DEFAULT_EXCITATION, seed=1, initial_state=state0, **noise)
    pipeline = None
    executor = DataTimeExecutor(lambda: pipeline.data_time)
    pipeline = MonitorPipeline(rotor, MonitorConfig(**monitor_settings(case.sensors)), margin_executor=executor)
    rows, monitor_s = [], 0.0
    for _ in range(int(seconds)):
        s = sim.step(1000)
        wall = time.perf_counter()
        pipeline.ingest(SampleBatch.from_measured(s.time, s.measured_azimuth, s.measured_omega, s.measured))
        statuses = pipeline.statuses()
        monitor_s += time.perf_counter() - wall
        found = pipeline.identified
        z = np.concatenate([np.abs(found.stiffness_deviation) / found.stiffness_std_calibrated,
                            np.abs(found.damping_deviation) / found.damping_std_calibrated])
        rows.append((float(s.time[-1]), statuses[0].level,
                     max(st.level for st in statuses[1:1 + rotor.n_blades]), statuses[0].message,
                     float(np.abs(found.stiffness_deviation).max()), float(np.abs(found.damping_deviation).max()),
                     float(z.max())))
    judged = [r for r in rows if r[0] > WARM_UP_S]
    alarm = [r for r in judged if max(r[1], r[2]) in (diagnostics.WARN, diagnostics.ERROR)]
    ramp_end = RUNUP_START_S + RUNUP_S if case.runup_from != 1.0 else WARM_UP_S
    last_alarm = max((r[0] for r in alarm), default=float("nan"))
    return {"label": case.label, "preset": case.preset, "sensors": case.sensors, "seconds": seconds,
            "alarm_s": len(alarm), "error_s": sum(1 for r in alarm if max(r[1], r[2]) == diagnostics.ERROR),
            "last_alarm_after_s": last_alarm - ramp_end if alarm else float("nan"),
            "max_dk": max(r[4] for r in judged), "max_dc": max(r[5] for r in judged),
            "within_3_sigma": float(np.mean([r[6] <= 3.0 for r in judged])),
            "final": diagnostics.LEVEL_NAMES[rows[-1][1]], "first_alarm": alarm[0][3] if alarm else "",
            "realtime_factor": seconds / monitor_s, "checks": pipeline.margin_checks}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="data per scenario, s")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--output", default=str(ROOT / "docs" / "speed-variation.md"))
    args = parser.parse_args(argv)
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run, CASES, [args.seconds] * len(CASES)))
    lines = [
        "# The monitor on healthy rotors whose speed varies",
        "",
        f"`python bench/speed_variation.py --seconds {args.seconds:g}` ({time.perf_counter() - start:.0f} s on "
        f"{machine_info()}). Healthy rotors, the monitor at its defaults (`MonitorConfig()`; on `typical` sensors "
        "with what they ask for, [sensors.md](sensors.md)), the simulator's default excitation and noise; "
        f"{args.seconds:g} s of data each, levels once per second; alarms counted after the {WARM_UP_S:g} s "
        "warm-up (stability or blade WARN/ERROR seconds). The deviations' truth is 0: the largest identified "
        "|dK| and |dC| after the warm-up, and the share of reports whose every deviation lies within 3 of its "
        "published sigmas. Real-time factor: data time over the monitor's own time (the simulation not "
        "counted), μ checks included. How the speed enters: [model.md](model.md).",
        "",
        "| scenario | preset | alarm s (ERROR s) | last alarm after the ramp's end | max abs dK | max abs dC | within 3 sigma "
        "| level at the end | μ checks | real-time factor |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        after = f"{r['last_alarm_after_s']:.0f} s" if "run-up" in r["label"] and r["alarm_s"] else "–"
        lines.append(f"| {r['label']} | {r['preset']} | {r['alarm_s']} ({r['error_s']}) | {after} | "
                     f"{r['max_dk'] * 100:.2f} % | {r['max_dc'] * 100:.1f} % | {r['within_3_sigma'] * 100:.0f} % | "
                     f"{r['final']} | {r['checks']} | {r['realtime_factor']:.1f}x |")
    first = [r for r in results if r["first_alarm"]]
    if first:
        lines += ["", "The first alarm's message, where there was one:", ""]
        lines += [f"- {r['label']}: {r['first_alarm']}" for r in first]
    text = "\n".join(lines) + "\n"
    pathlib.Path(args.output).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
