"""A simulated fleet: rotors whose blades age from one ground run to the next, one bag per run.

Each run is :class:`grstab.simulate.RotorSimulator` (the simulator node's default excitation,
noise and initial lag) at constant per-blade deviations, written without DDS as a rosbag2 bag
with ``/gr/rotor_state`` (1 kHz, CDR by :class:`grstab.bag.rotor_state_cdr.RotorStateLayout`) and
``/gr/sim/truth`` (10 Hz), the rotor named in ``custom_data`` (:data:`grstab.fleet.runs.ROTOR_ID_KEY`),
log times from the run's start date. Layout: ``ROOT/<rotor>/run_<nnnn>/``. Used by
``bench/bench_fleet.py`` and the fleet tests.
"""
from __future__ import annotations

import datetime
import os
import pathlib
from dataclasses import dataclass

import numpy as np

from ..aging import Constant
from ..bag import BagWriter
from ..bag.rotor_state_cdr import RotorStateArrays, RotorStateLayout
from ..outputs import FRAME_ID, ROTOR_STATE, SIM_TRUTH, TOPICS, header_fields
from ..presets import preset
from ..simulate import (DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator,
                        channel_slices)
from .runs import ROTOR_ID_KEY

RATE_HZ = 1000.0
TRUTH_RATE_HZ = 10.0
EPOCH = datetime.datetime(2026, 1, 5, 8, 0, tzinfo=datetime.timezone.utc)
"""The first run's start (log time) of every generated rotor."""


@dataclass(frozen=True)
class RotorAging:
    """One rotor of a generated fleet: per-blade deviations at its first run (``stiffness0``,
    ``damping0``, (N,)) and their change per day (``stiffness_per_day``, ``damping_per_day``,
    (N,), relative per day); runs every ``days_between_runs`` days."""

    name: str
    stiffness0: tuple[float, ...]
    damping0: tuple[float, ...]
    stiffness_per_day: tuple[float, ...]
    damping_per_day: tuple[float, ...]
    days_between_runs: float = 1.0
    preset: str = "sanches2013"

    def deviations(self, run: int) -> tuple[np.ndarray, np.ndarray]:
        """(stiffness, damping) deviations (N,) of run ``run`` (0-based)."""
        days = run * self.days_between_runs
        return (np.asarray(self.stiffness0) + days * np.asarray(self.stiffness_per_day),
                np.asarray(self.damping0) + days * np.asarray(self.damping_per_day))


def default_fleet(rotors: int = 8, n_blades: int = 4) -> list[RotorAging]:
    """``rotors`` rotors of different aging: rotor k's blade ``k % N`` loses stiffness at
    ``0.2 k`` % per day from a small offset and every damper loses ``0.5 k`` % per day (rotor 0 does not age)."""
    fleet = []
    for k in range(rotors):
        dk_rate = np.zeros(n_blades)
        dk_rate[k % n_blades] = 0.002 * k
        fleet.append(RotorAging(name=f"rotor{k + 1:02d}", stiffness0=tuple(np.full(n_blades, 0.005 * (k % 3))),
                                damping0=(0.0,) * n_blades, stiffness_per_day=tuple(dk_rate),
                                damping_per_day=tuple(np.full(n_blades, -0.005 * k))))
    return fleet


def write_run(path: str | os.PathLike, aging: RotorAging, run: int, duration_s: float, seed: int = 0,
              chunk_s: float = 1.0) -> pathlib.Path:
    """Simulate run ``run`` of ``aging``'s rotor for ``duration_s`` s and write it as the bag ``path``
    (streamed: ``chunk_s`` of samples in memory at a time)."""
    rotor = preset(aging.preset)
    dk, dc = aging.deviations(run)
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD

    sim = RotorSimulator(rotor, 1.0 / RATE_HZ, stiffness_aging=tuple(Constant(float(v)) for v in dk),
                         damping_aging=tuple(Constant(float(v)) for v in dc), excitation=DEFAULT_EXCITATION,
                         noise_std=DEFAULT_NOISE_STD, seed=seed, initial_state=state0)
    start_ns = int((EPOCH + datetime.timedelta(days=run * aging.days_between_runs)).timestamp()) * 1_000_000_000
    layout = RotorStateLayout(len(FRAME_ID.encode()) + 1, rotor.n_blades)
    slices = channel_slices(rotor.n_blades)
    total = int(round(duration_s * RATE_HZ))
    chunk = max(1, int(round(chunk_s * RATE_HZ)))
    truth_every = int(round(RATE_HZ / TRUTH_RATE_HZ))
    path = pathlib.Path(path)
    with BagWriter(path, custom_data={ROTOR_ID_KEY: aging.name}) as writer:
        for topic in (ROTOR_STATE, SIM_TRUTH):
            writer.add_topic(topic, TOPICS[topic].type_name, offered_qos_profiles=(TOPICS[topic].qos,))
        done = 0
        while done < total:
            s = sim.step(min(chunk, total - done))
            ns = np.round(s.time * 1e9).astype(np.int64)
            arrays = RotorStateArrays(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000, azimuth=s.azimuth,
                                      omega=s.omega, frame_id=FRAME_ID,
                                      **{name: s.measured[:, where] for name, where in slices.items()})
            for i, data in enumerate(layout.encode(arrays)):
                if (done + i) % truth_every == 0:
                    writer.write_message(SIM_TRUTH, {
                        "header": header_fields(float(s.time[i])), "preset": rotor.name, "omega": float(s.omega[i]),
                        "stiffness_deviation": dk, "damping_deviation": dc, "damper_law": list(rotor.damper_law),
                        "damper_slope": rotor.aged(dk, dc).lag_damping}, start_ns + int(ns[i]))
                writer.write(ROTOR_STATE, data, start_ns + int(ns[i]))
            done += s.time.size
    return path


def write_fleet(root: str | os.PathLike, fleet: list[RotorAging], runs: int, duration_s: float,
                seed: int = 0) -> list[pathlib.Path]:
    """Every rotor's ``runs`` runs under ``root`` (``ROOT/<rotor>/run_<nnnn>``); returns the bags."""
    bags = []
    for k, aging in enumerate(fleet):
        for run in range(runs):
            bags.append(write_run(pathlib.Path(root) / aging.name / f"run_{run:04d}", aging, run, duration_s,
                                  seed=seed + 1000 * k + run))
    return bags
