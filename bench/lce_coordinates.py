"""The monitor's sliding-window LCE in raw SI against energy coordinates (``lce_coordinates``).

    . ros2_ws/env.sh && python bench/lce_coordinates.py        # about 10 s

The same 40 s nominal sanches2013 stream (1 kHz, excited, noisy) through ``MonitorPipeline``
with windows of 3 s and 10 s: the largest exponent at 6 s of data (start-up), and the median and
spread of the reports after 15 s (settled). The Floquet value is -0.091 1/s. Prints markdown
(docs/lce.md quotes it).
"""
from __future__ import annotations

import sys

sys.path.insert(0, __import__("pathlib").Path(__file__).resolve().parent.as_posix())

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from grstab.excitation import ExcitationSettings  # noqa: E402
from grstab.pipeline import LceReport, MonitorConfig, MonitorPipeline, SampleBatch  # noqa: E402
from grstab.presets import sanches2013  # noqa: E402
from grstab.simulate import RotorSimulator  # noqa: E402


def main() -> int:
    rotor = sanches2013()
    sim = RotorSimulator(rotor, 1e-3, excitation=ExcitationSettings(force_std=200.0),
                         noise_std={"lag_angle": 1e-5, "lag_rate": 1e-4, "lag_acceleration": 1e-2}, seed=3)
    s = sim.step(40000)
    batch = SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured)
    print(f"{machine_info()}.\n")
    print("| window | coordinates | largest at 6 s (1/s) | median after 15 s (1/s) | std after 15 s (1/s) |")
    print("|---|---|---|---|---|")
    for window_s in (3.0, 10.0):
        for coordinates in ("si", "energy"):
            pipe = MonitorPipeline(rotor, MonitorConfig(window_s=window_s, margin_period_s=0.0,
                                                        lce_coordinates=coordinates))
            reports = [r for r in pipe.ingest(batch) if isinstance(r, LceReport)]
            t = np.array([r.stamp for r in reports])
            largest = np.array([r.estimate.exponents[0] for r in reports])
            start = largest[np.argmin(np.abs(t - 6.0))]
            late = largest[t > 15.0]
            print(f"| {window_s:g} s | {coordinates} | {start:+.4f} | {np.median(late):+.4f} | {np.std(late):.1e} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
