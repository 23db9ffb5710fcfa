"""The sample bags in ``bags/`` (see bags/README.md): readable by independent tools, showing what
their scenario is about, and reproducible by the project's own tools.

- every bag: rosbags' AnyReader and Foxglove's TypeScript stack (tools/ts-verify) read and decode
  every message with the same counts, and metadata.yaml passes the rosbag2 key validator;
- each bag's content says what bags/README.md says it shows (from the monitor's own outputs and
  the simulator truth);
- ``nominal`` is regenerated with ``tools/scenario.py`` and compared with the committed bag
  statistically (the monitor's timing differs between runs, so not bit for bit).
"""
import pathlib
import sys

import numpy as np
import pytest
import yaml

from bag_samples import rosbags_read, ts_verify
from grstab.bag.metadata import validate
from grstab.outputs import DIAGNOSTICS, LCE, MARGIN, ROTOR_STATE, SIM_TRUTH, BLADE_HEALTH
from grstab.report import read_series, summarize

ROOT = pathlib.Path(__file__).resolve().parents[1]
BAGS = {name: ROOT / "bags" / name for name in ("nominal", "stiffness_drift", "damper_failure", "limit_cycle")}
ALL_TOPICS = {ROTOR_STATE, SIM_TRUTH, LCE, MARGIN, BLADE_HEALTH, DIAGNOSTICS}


@pytest.fixture(scope="module")
def summaries():
    return {name: summarize(read_series(bag)) for name, bag in BAGS.items()}


@pytest.mark.parametrize("name", BAGS)
def test_independent_readers_agree(name):
    bag = BAGS[name]
    assert (bag / "metadata.yaml").is_file(), f"{bag} is missing: see bags/README.md"
    assert validate(yaml.safe_load((bag / "metadata.yaml").read_text())) == []
    seen = rosbags_read(bag)
    assert ALL_TOPICS <= set(seen)
    assert all(info["qos"] for info in seen.values())  # every topic carries its offered QoS
    counts = {topic: info["count"] for topic, info in seen.items()}
    assert all(len(info["messages"]) == info["count"] for info in seen.values())  # all decoded
    report = ts_verify(bag)
    assert {t: v["count"] for t, v in report["topics"].items()} == counts


def test_nominal_shows_a_stable_rotor(summaries):
    s = summaries["nominal"]
    assert s["rotor_state_samples"] == 25000 and s["final_stability_level"] == "OK"
    assert s["margin_stiffness"]["final"] == pytest.approx(0.085, abs=0.005)
    assert s["lce_largest_1_per_s"]["median"] == pytest.approx(-0.091, abs=0.02)


def test_stiffness_drift_shows_the_alarms_before_the_onset(summaries):
    s = summaries["stiffness_drift"]
    assert s["first_warn_data_s"] < s["first_error_data_s"] < s["true_onset_s"]
    assert s["final_stability_level"] == "ERROR"


def test_damper_failure_shows_blade_3(summaries):
    s = summaries["damper_failure"]
    dc = s["identified_final"]["damping_deviation"]
    assert dc[2] == pytest.approx(-1.0, abs=0.05) and max(abs(dc[k]) for k in (0, 1, 3)) < 0.05


def test_limit_cycle_shows_a_warn(summaries):
    s = summaries["limit_cycle"]
    assert s["final_stability_level"] == "WARN" and "limit cycle" in s["final_stability_message"]
    assert abs(s["lce_largest_1_per_s"]["median"]) < 0.02


@pytest.mark.dds
@pytest.mark.slow
def test_nominal_regenerates_statistically(tmp_path):
    sys.path.insert(0, str(ROOT / "tools"))
    import scenario  # tools/scenario.py, as bags/README.md gives it

    fresh = scenario.run("nominal", tmp_path / "nominal", domain_id=100, quiet=True)
    old, new = read_series(BAGS["nominal"]), read_series(fresh)
    assert new.state_count == old.state_count == 25000
    # the simulated motion: same seed, same model -> the same lag and hub statistics
    for name in ("lag_angle", "hub_displacement"):
        np.testing.assert_allclose(np.std(getattr(new, name), axis=0), np.std(getattr(old, name), axis=0), rtol=0.02)
    # the monitor's outputs: same margins, LCE and identification within their noise
    for uncertain in ("stiffness", "damping"):
        # within 10 %: the lag-compensated identification (the trend, where it is chosen) is noisier than
        # the window mean the bag was recorded with, and a check can take a spurious few-tenths-of-a-per-cent
        # deviation into the model
        np.testing.assert_allclose(new.margin[uncertain]["margin"][-1], old.margin[uncertain]["margin"][-1], rtol=0.1)
    late_old = old.lce_largest[old.lce_converged & (old.lce_t > 12.0)]
    late_new = new.lce_largest[new.lce_converged & (new.lce_t > 12.0)]
    assert np.median(late_new) == pytest.approx(np.median(late_old), abs=0.01)
    assert abs(new.lce_t.size - old.lce_t.size) <= 0.05 * old.lce_t.size
    std = np.hypot(new.health_dk_std[-1], old.health_dk_std[-1])
    assert np.all(np.abs(new.health_dk[-1] - old.health_dk[-1]) < 4 * std)
