"""grstab fleet: a small generated fleet through a Dask LocalCluster (2 worker processes, one thread
each), against the serial analyze-bag; bad bags reported, re-runs skipped, trends recovered.

The fleet command runs as a subprocess in its own session (killed with its cluster on a timeout,
so no worker outlives a test); the bags are made by grstab.fleet.generate (the simulator, no DDS).
"""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from grstab.fleet.generate import RotorAging, write_run
from grstab.fleet.runs import content_hash, find_bags, rotor_id
from grstab.fleet.trend import fit_line
from test_analyze_bag import read_plain, without_timing

GRSTAB = str(pathlib.Path(sys.executable).with_name("grstab"))
# short bags: 1 s windows, one margin check per bag
PARAMS = ["--window-s", "1", "--id-window-s", "1", "--margin-period-s", "2.5"]
DRIFT_PER_DAY = 0.01
DURATION_S = 3.0


def grstab(*args, timeout=300):
    """The console script in its own session; (return code, stdout, stderr). On a timeout the whole
    process group (the command and its Dask workers) is killed and the test fails."""
    proc = subprocess.Popen([GRSTAB, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"grstab {' '.join(map(str, args))} did not finish in {timeout} s")
    return proc.returncode, out, err


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """Two rotors (one drifting DRIFT_PER_DAY in every blade's stiffness, one steady), a truncated
    bag and a file that is not a bag."""
    root = tmp_path_factory.mktemp("fleet")
    drifting = RotorAging("drifting", (0.0,) * 4, (0.0,) * 4, (DRIFT_PER_DAY,) * 4, (0.0,) * 4)
    steady = RotorAging("steady", (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, days_between_runs=2.0)
    for run in range(4):
        write_run(root / "drifting" / f"run_{run:04d}", drifting, run, DURATION_S, seed=run)
    for run in range(2):
        write_run(root / "steady" / f"run_{run:04d}", steady, run, DURATION_S, seed=10 + run)
    truncated = shutil.copytree(root / "steady" / "run_0001", root / "steady" / "run_0002")
    for mcap in truncated.glob("*.mcap"):
        mcap.rename(mcap.with_name("run_0002_0.mcap"))
        data = (truncated / "run_0002_0.mcap").read_bytes()
        (truncated / "run_0002_0.mcap").write_bytes(data[:len(data) // 2])
    (truncated / "metadata.yaml").write_text((truncated / "metadata.yaml").read_text().replace("run_0001_0", "run_0002_0"))
    (root / "drifting" / "notes.mcap").write_text("not a bag\n")
    return root


@pytest.fixture(scope="module")
def first_run(fleet):
    code, out, err = grstab("fleet", fleet, "--workers", "2", "--json", *PARAMS)
    return code, json.loads(out), err


def test_fleet_reports_every_bag_and_the_bad_ones(fleet, first_run):
    code, payload, err = first_run
    assert code == 1, err  # some bags failed
    bags = {pathlib.Path(b["path"]).relative_to(fleet).as_posix(): b for b in payload["bags"]}
    assert set(bags) == {*(f"drifting/run_{i:04d}" for i in range(4)), "steady/run_0000", "steady/run_0001",
                         "steady/run_0002", "drifting/notes.mcap"}
    for name, bag in bags.items():
        assert {"path", "rotor", "status", "error", "final_level", "min_margin", "seconds"} <= set(bag)
        if name in ("steady/run_0002", "drifting/notes.mcap"):
            assert bag["status"] == "failed" and "\n" not in bag["error"] and bag["final_level"] is None
        else:
            assert bag["status"] == "ok" and bag["error"] is None, bag["error"]
            assert bag["final_level"] in ("OK", "WARN", "ERROR", "STALE") and 0.0 < bag["min_margin"] < 0.2
            assert bag["rotor"] == name.split("/")[0] and bag["seconds"] > 0
            assert (fleet / f"{name}_analysis" / "metadata.yaml").exists()
    assert "not an MCAP file" in bags["drifting/notes.mcap"]["error"]
    assert "recover" in bags["steady/run_0002"]["error"]  # truncated: the hint to recover it
    assert "FAILED" not in err and "bags, 2 failed" in err  # the progress bar on stderr
    assert [r["rotor"] for r in payload["rotors"]][:2] == ["drifting", "steady"]  # worst first
    for table in (*payload["tables"]["runs"], *payload["tables"]["trends"], payload["report"]):
        assert pathlib.Path(table).stat().st_size > 0
    assert not list(fleet.rglob(".fleet-partial-*"))


def test_results_equal_the_serial_analyze_bag(fleet, first_run, tmp_path):
    _, payload, _ = first_run
    bags = {pathlib.Path(b["path"]).relative_to(fleet).as_posix(): b for b in payload["bags"]}
    for name in ("drifting/run_0003", "steady/run_0000"):
        code, out, err = grstab("analyze-bag", fleet / name, "-o", tmp_path / name, "--json", *PARAMS)
        assert code == 0, err
        summary, row = json.loads(out), bags[name]
        assert without_timing(read_plain(tmp_path / name)) == without_timing(read_plain(fleet / f"{name}_analysis"))
        for uncertain, margin in row["margins"].items():
            assert margin["final"] == summary[f"margin_{uncertain}"]["final"]
            assert margin["min"] == summary[f"margin_{uncertain}"]["min"]
        assert row["deviations"] == summary["identified_final"]
        assert row["final_level"] == summary["final_stability_level"]


def test_a_rerun_skips_what_was_analysed(fleet, first_run):
    code, out, _ = grstab("fleet", fleet, "--workers", "0", "--json", *PARAMS)
    payload = json.loads(out)
    assert code == 1 and pathlib.Path(payload["report"]).parent == fleet
    ok = [b for b in payload["bags"] if b["status"] == "ok"]
    assert len(ok) == 6 and all(b["cached"] for b in ok)
    assert payload["run"]["analysed"] == 0 and payload["run"]["skipped"] == 6
    first = {b["path"]: b for b in first_run[1]["bags"]}
    for bag in ok:
        assert {k: v for k, v in bag.items() if k not in ("seconds", "cached")} == \
            {k: v for k, v in first[bag["path"]].items() if k not in ("seconds", "cached")}


def test_the_trend_recovers_the_per_run_drift(first_run):
    _, payload, _ = first_run
    drifting = next(r for r in payload["rotors"] if r["rotor"] == "drifting")
    assert drifting["runs"] == 4 and drifting["failed"] == 1
    for blade in range(1, 5):
        trend = drifting["trends"][f"stiffness_deviation_blade{blade}"]
        assert trend["slope_per_day_std"] < 0.5 * DRIFT_PER_DAY  # the drift is resolved
        assert abs(trend["slope_per_day"] - DRIFT_PER_DAY) < 3.0 * trend["slope_per_day_std"], trend
    assert drifting["trends"]["margin_stiffness"]["slope_per_day"] < 0.0
    zero = drifting["forecast"]["zero"]
    assert zero is not None and zero["set"] == "stiffness" and zero["days_std"] is not None
    steady = next(r for r in payload["rotors"] if r["rotor"] == "steady")
    assert steady["failed"] == 1 and steady["runs"] == 2


def test_fit_line_and_its_crossing():
    rng = np.random.default_rng(1)
    x = np.arange(20.0)
    sigma = np.full(20, 0.01)
    slopes, stds = [], []
    for _ in range(200):
        fit = fit_line(x, 0.08 - 0.002 * x + sigma * rng.standard_normal(20), sigma)
        slopes.append(fit.slope)
        stds.append(fit.slope_std)
    assert np.std(slopes) == pytest.approx(np.mean(stds), rel=0.15)  # the stated uncertainty is the scatter's
    exact = fit_line([0.0, 1.0, 2.0], [0.08, 0.07, 0.06])
    assert exact.crossing(0.0)[0] == pytest.approx(8.0) and exact.crossing(0.0)[1] == pytest.approx(0.0, abs=1e-9)
    assert fit_line([0.0, 1.0], [0.1, 0.2]).crossing(0.0) == (None, None)  # rising: never
    assert fit_line([1.0, 1.0], [0.1, 0.2]) is None


def test_find_bags_rotor_and_hash(fleet):
    found = [p.relative_to(fleet).as_posix() for p, _ in find_bags([fleet])]
    assert "drifting/run_0000" in found and not any(f.endswith("_analysis") for f in found)
    assert rotor_id(fleet / "drifting" / "run_0001", fleet) == "drifting"  # from custom_data
    bag = fleet / "drifting" / "run_0000"
    assert content_hash(bag, {"a": 1}) == content_hash(bag, {"a": 1}) != content_hash(bag, {"a": 2})


def test_a_bag_given_with_an_output_directory(fleet, tmp_path):
    code, out, err = grstab("fleet", fleet / "steady" / "run_0000", "--workers", "0", "--output", tmp_path / "new" / "results",
                            "--json", *PARAMS)
    assert code == 0, err
    payload = json.loads(out)
    assert [b["status"] for b in payload["bags"]] == ["ok"]
    assert (tmp_path / "new" / "results" / "run_0000_analysis" / "metadata.yaml").exists()
    assert pathlib.Path(payload["report"]) == tmp_path / "new" / "results" / "fleet_report.png"
