"""grstab analyze-bag / plot / bag: the monitor pipeline over a simulated bag, offline.

The bags are made here: grstab.simulate.RotorSimulator (sanches2013, excited, light noise) ->
RotorState / SimTruth dicts -> BagWriter.write_message. The runs that compute μ margins go
through the ``grstab`` console script in a subprocess (one BLAS thread, as the command sets it);
the others run ``grstab.cli.main`` in-process with the margin checks off.
"""
import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest
import yaml

from bag_samples import rosbags_read, ts_verify
from grstab import diagnostics
from grstab.bag import BagReader, BagWriter, MessageDefinition
from grstab.cli import main
from grstab.excitation import ExcitationSettings
from grstab.outputs import (BLADE_HEALTH, DIAGNOSTICS, LCE, MARGIN, RESULT_TOPICS, ROTOR_STATE, SIM_TRUTH, TOPICS,
                            header_fields)
from grstab.presets import sanches2013
from grstab.simulate import RotorSimulator, channel_slices
from test_outputs import plain

ROTOR = sanches2013()
GRSTAB = str(pathlib.Path(sys.executable).with_name("grstab"))
# 3 s LCE window, 2 s identification window (the bag is short), one margin check at 4 s
FAST = ["--window-s", "3", "--id-window-s", "2", "--lce-convergence-tol", "0.03", "--margin-period-s", "4"]
NO_MARGIN = ["--window-s", "1", "--id-window-s", "1", "--margin-period-s", "0"]
TIMING_KEYS = ("compute_time", "margin_stiffness_compute_time_s", "margin_damping_compute_time_s")


def write_sim_bag(path, seconds, *, truth=True, jump=None, short_rows=(), garbage_rows=()):
    """A bag of ``seconds`` of the nominal rotor at 1 kHz (truth at 10 Hz). ``jump=(t, s)``: stamps
    (and log times) from sim time ``t`` on are ``s`` later (a gap); rows ``short_rows`` (0-based
    sample indices) lack the last blade's lag angle; rows ``garbage_rows`` are bytes that are not a
    RotorState (what a raw recorder stores from a broken publisher)."""
    sim = RotorSimulator(ROTOR, 1e-3, excitation=ExcitationSettings(force_std=2000.0),
                         noise_std={"lag_acceleration": 1e-2, "lag_rate": 1e-4}, seed=7)
    slices = channel_slices(ROTOR.n_blades)
    with BagWriter(path) as writer:
        for topic in (ROTOR_STATE, SIM_TRUTH) if truth else (ROTOR_STATE,):
            writer.add_topic(topic, TOPICS[topic].type_name, offered_qos_profiles=(TOPICS[topic].qos,))
        index = 0
        for _ in range(round(seconds * 10)):
            shift = jump[1] if jump and sim.time >= jump[0] - 1e-9 else 0.0
            if truth:
                t = sim.truth()
                writer.write_message(SIM_TRUTH, {
                    "header": header_fields(t.time + shift), "preset": ROTOR.name, "omega": t.omega,
                    "stiffness_deviation": t.stiffness_deviation, "damping_deviation": t.damping_deviation,
                    "damper_law": list(t.damper_law), "damper_slope": t.damper_slope}, round((t.time + shift) * 1e9))
            s = sim.step(100)
            for i, t in enumerate(s.time + shift):
                msg = {"header": header_fields(t), "azimuth": s.azimuth[i], "omega": s.omega[i],
                       **{name: s.measured[i, where] for name, where in slices.items()}}
                if index in short_rows:
                    msg["lag_angle"] = msg["lag_angle"][:-1]
                if index in garbage_rows:
                    writer.write(ROTOR_STATE, b"\x00\x01\x00\x00" + b"\xff" * (1 + index % 50), round(t * 1e9))
                else:
                    writer.write_message(ROTOR_STATE, msg, round(t * 1e9))
                index += 1
    return path


def run_grstab(*args, check=True):
    """The console script in a subprocess: (return code, stdout, stderr)."""
    done = subprocess.run([GRSTAB, *map(str, args)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
    if check:
        assert done.returncode == 0, done.stderr
    return done.returncode, done.stdout, done.stderr


def read_plain(bag) -> dict:
    """topic -> [(log time, decoded message as dicts)] of a bag, by BagReader."""
    out: dict = {}
    with BagReader(bag) as reader:
        for item in reader.messages():
            out.setdefault(item.topic, []).append((item.log_time_ns, plain(item.message)))
    return out


def without_timing(value):
    """A message/summary with the wall-clock quantities removed (they differ between runs)."""
    if isinstance(value, dict):
        if value.get("key") in TIMING_KEYS:
            return None
        return {k: without_timing(v) for k, v in value.items()
                if k not in TIMING_KEYS and k not in ("timing", "mean_compute_s", "output_bag", "report")}
    if isinstance(value, (list, tuple)):
        return [without_timing(v) for v in value]
    return value


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    return write_sim_bag(tmp_path_factory.mktemp("sim") / "nominal", 5.0)


@pytest.fixture(scope="module")
def analysed(sim_bag):
    """One analysis with a margin check: (summary, output bag, report png)."""
    out, png = sim_bag.parent / "nominal_out", sim_bag.parent / "report.png"
    _, stdout, _ = run_grstab("analyze-bag", sim_bag, "-o", out, "--json", "--report", png, *FAST)
    return json.loads(stdout), out, png


@pytest.fixture(scope="module")
def offline_margin():
    """mu margins of the nominal rotor at defaults, computed directly (one BLAS thread)."""
    code = ("import json; from grstab.margin import mu_margin; from grstab.presets import sanches2013; "
            "r = sanches2013(); print(json.dumps({u: mu_margin(r, r.omega_nominal, uncertain=u).margin "
            "for u in ('stiffness', 'damping')}))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
    return json.loads(done.stdout)


def test_summary_has_the_keys_and_the_counts(analysed):
    summary, out, _ = analysed
    for key in ("rotor_state_samples", "duration_s", "margin_stiffness", "margin_damping", "lce_largest_1_per_s",
                "identified_final", "truth_final", "first_warn_s", "first_error_s", "final_stability_level",
                "final_stability_message", "true_max_multiplier_final", "analysis", "timing", "report"):
        assert key in summary, key
    assert summary["rotor_state_samples"] == 5000 and summary["duration_s"] == pytest.approx(4.999)
    a = summary["analysis"]
    assert (a["accepted"], a["rejected"], a["gaps"], a["margin_checks"], a["margin_failures"]) == (5000, 0, 0, 1, 0)
    assert a["rotor"] == "sanches2013" and a["output_bag"] == str(out)
    for uncertain in ("stiffness", "damping"):
        m = summary[f"margin_{uncertain}"]
        assert m["checks"] == 1 and m["first"] == m["final"] == m["min"] and m["floquet_confirmed"] == 1
    # a 3 s window fluctuates by about +-0.2 1/s around the Floquet value (-0.09 1/s): the median is < 0
    assert summary["lce_largest_1_per_s"]["median"] < 0.0
    assert len(summary["identified_final"]["stiffness_deviation"]) == ROTOR.n_blades
    assert summary["final_stability_level"] == "OK" and summary["first_warn_s"] is None
    assert summary["true_max_multiplier_final"] < 1.0
    assert summary["timing"]["real_time_factor"] == pytest.approx(summary["timing"]["data_s"] / summary["timing"]["wall_s"])


def test_output_bag_is_self_contained_and_read_by_independent_tools(analysed, sim_bag):
    _, out, _ = analysed
    with BagReader(out) as reader:
        assert set(reader.topics) == {ROTOR_STATE, SIM_TRUTH, *RESULT_TOPICS}
        for topic in reader.topics:
            assert reader.topics[topic].type == TOPICS[topic].type_name
        copies = {t: [(m.log_time_ns, m.data) for m in reader.messages(t, decode=False)] for t in (ROTOR_STATE, SIM_TRUTH)}
    with BagReader(sim_bag) as reader:
        for topic, messages in copies.items():  # the raw messages as recorded
            assert [(m.log_time_ns, m.data) for m in reader.messages(topic, decode=False)] == messages
    seen = rosbags_read(out)
    with BagReader(out) as reader:
        assert {t: v["count"] for t, v in seen.items()} == {t: v.message_count for t, v in reader.topics.items()}
    assert all(len(v["messages"]) == v["count"] for v in seen.values())
    assert seen[MARGIN]["qos"][0].durability.name == "TRANSIENT_LOCAL"
    ts = ts_verify(out)
    assert {t: v["count"] for t, v in ts["topics"].items()} == {t: v["count"] for t, v in seen.items()}
    custom = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert json.loads(custom["grstab.analyze_bag.parameters"])["margin_period_s"] == 4.0  # the run's settings
    assert custom["grstab.analyze_bag.rotor"] == "sanches2013"


def test_results_are_plausible(analysed, offline_margin):
    _, out, _ = analysed
    messages = read_plain(out)
    margins = {m["uncertain"]: m for _, m in messages[MARGIN]}
    for uncertain, margin in margins.items():  # the identified nominal is the true one within 0.1 %
        assert margin["margin"] == pytest.approx(offline_margin[uncertain], rel=0.02), uncertain
        assert margin["blades"] == [1, 2, 3, 4] and margin["floquet_confirmed"]
        # the first check comes after half the identification window (1 s), the next a period later
        assert margin["header"]["stamp"] == {"sec": 1, "nanosec": 0} and margin["n_h"] == 30
    assert margins["stiffness"]["margin"] == pytest.approx(0.083, abs=0.005)
    lce = [m for _, m in messages[LCE]]
    assert lce[-1]["window_s"] == pytest.approx(3.0)
    converged = [m["exponents"][0] for m in lce if m["converged"]]  # a 3 s window: +-0.2 1/s about -0.09
    assert len(converged) >= 3 and sorted(converged)[len(converged) // 2] < 0.0
    health = messages[BLADE_HEALTH][-1][1]
    assert max(map(abs, health["stiffness_deviation"])) < 0.01 and health["worst_blade"] == 0
    assert all(s > 0 for s in health["stiffness_deviation_std"])
    diag = [m for _, m in messages[DIAGNOSTICS]]
    stamps = [d["header"]["stamp"]["sec"] + 1e-9 * d["header"]["stamp"]["nanosec"] for d in diag]
    assert stamps == pytest.approx([1.0, 2.0, 3.0, 4.0, 4.999])  # 1 Hz of data time, and at the end
    names = [s["name"] for s in diag[-1]["status"]]
    assert names == [diagnostics.STABILITY, *(diagnostics.blade_status_name(k) for k in range(4)), diagnostics.GEAR,
                     diagnostics.INPUT]
    assert {s["hardware_id"] for s in diag[-1]["status"]} == {"sanches2013"}
    assert diag[-1]["status"][0]["level"] == diagnostics.OK and diag[0]["status"][0]["level"] == diagnostics.STALE
    log_times = [t for topic in messages.values() for t, _ in topic]
    assert min(log_times) >= 0 and len(log_times) == sum(len(v) for v in messages.values())


def test_analysis_is_deterministic(analysed, sim_bag):
    summary, out, _ = analysed
    again = sim_bag.parent / "nominal_again"
    _, stdout, _ = run_grstab("analyze-bag", sim_bag, "-o", again, "--json", *FAST)
    assert without_timing(json.loads(stdout)) == without_timing(summary)
    assert without_timing(read_plain(again)) == without_timing(read_plain(out))


def test_refuses_to_overwrite(analysed, sim_bag, capsys):
    _, out, _ = analysed
    before = (out / "metadata.yaml").stat().st_mtime_ns
    assert main(["analyze-bag", str(sim_bag), "-o", str(out), *NO_MARGIN]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert (out / "metadata.yaml").stat().st_mtime_ns == before


def test_plot_and_report_write_pngs(analysed, tmp_path, capsys):
    _, out, png = analysed
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    target = tmp_path / "plots" / "again.png"
    assert main(["plot", str(out), "-o", str(target)]) == 0
    assert capsys.readouterr().out.strip() == str(target)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and target.stat().st_size > 20_000


def test_bag_info_and_recover(analysed, capsys):
    _, out, _ = analysed
    assert main(["bag", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["topics"][ROTOR_STATE]["count"] == 5000 and info["topics"][MARGIN]["count"] == 2
    assert main(["bag", "recover", str(out)]) == 0
    assert "(complete)" in capsys.readouterr().out


def test_default_output_next_to_the_bag_and_rotor_from_truth(sim_bag, capsys):
    assert main(["analyze-bag", str(sim_bag), *NO_MARGIN]) == 0  # no --preset: sanches2013 from the truth
    default = sim_bag.parent / "nominal_analysis"
    assert "rotor: sanches2013" in capsys.readouterr().out.replace("rotor=", "rotor: ")
    with BagReader(default) as reader:
        assert reader.topics[MARGIN].message_count == 0 and reader.topics[LCE].message_count > 0
    shutil.rmtree(default)


def test_rotor_contradicting_the_sim_truth_is_refused(sim_bag, tmp_path, capsys):
    out = tmp_path / "wrong"
    assert main(["analyze-bag", str(sim_bag), "-o", str(out), "--preset", "hammond1974", *NO_MARGIN]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"grstab: {sim_bag}: the simulator ran sanches2013 (/gr/sim/truth); "
                                                  "the given rotor hammond1974 differs in static_moment, inertia")
    assert "add --force-rotor to analyse with hammond1974 anyway" in err
    assert not out.exists()
    # a YAML rotor that changes a field the truth's preset fixes, or the dampers, is refused the same way
    stiff = tmp_path / "stiff.yaml"
    stiff.write_text("preset: sanches2013\nlag_stiffness: 50000\n")
    assert main(["analyze-bag", str(sim_bag), "-o", str(out), "--rotor", str(stiff), *NO_MARGIN]) == 2
    assert "the given rotor stiff differs in lag_stiffness:" in capsys.readouterr().err
    assert main(["analyze-bag", str(sim_bag), "-o", str(out), "--preset", "sanches2013", "--damper", "saturated",
                 "--cl-ratio", "0.5", *NO_MARGIN]) == 2
    assert "differs in lag_damping, damper_law (the simulator's: linear)" in capsys.readouterr().err


def test_forced_rotor_runs_and_says_so(sim_bag, tmp_path, capsys):
    out = tmp_path / "forced"
    assert main(["analyze-bag", str(sim_bag), "-o", str(out), "--preset", "hammond1974", "--force-rotor", "--json",
                 *NO_MARGIN]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["analysis"]["rotor"] == "hammond1974"
    assert summary["warning"].startswith("rotor forced (--force-rotor): the simulator ran sanches2013")
    custom = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert custom["grstab.analyze_bag.rotor_mismatch"].startswith("the simulator ran sanches2013")


def test_rotor_equal_to_the_simulated_one_is_accepted(sim_bag, tmp_path, capsys):
    copy = tmp_path / "my_copy.yaml"
    copy.write_text("preset: sanches2013\nomega_nominal: 30.0\n")  # a field the pipeline does not use
    out = tmp_path / "copy"
    assert main(["analyze-bag", str(sim_bag), "-o", str(out), "--rotor", str(copy), "--json", *NO_MARGIN]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["analysis"]["rotor"] == "my_copy" and "warning" not in summary


def test_wrong_length_samples_are_rejected_and_counted(tmp_path, capsys):
    bag = write_sim_bag(tmp_path / "short", 1.5, truth=False, short_rows={100, 101, 102})
    assert main(["analyze-bag", str(bag), "--preset", "sanches2013", "--json", *NO_MARGIN]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["analysis"]["accepted"], summary["analysis"]["rejected"]) == (1497, 3)
    final = read_plain(tmp_path / "short_analysis")[DIAGNOSTICS][-1][1]["status"][-1]
    assert final["level"] == diagnostics.WARN and {"key": "rejected_wrong_length", "value": "3"} in final["values"]


def test_undecodable_samples_are_counted_as_the_node_counts_them(tmp_path, capsys):
    """Bytes that are not a RotorState: counted (rejected_undecodable), copied into the output bag
    as they are, and the rest analysed (the node counts them the same way: tests/test_monitor_node.py)."""
    bag = write_sim_bag(tmp_path / "garbage", 1.5, truth=False, garbage_rows={10, 500, 501})
    assert main(["analyze-bag", str(bag), "--preset", "sanches2013", "--json", *NO_MARGIN]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["analysis"]["accepted"], summary["analysis"]["rejected"]) == (1497, 3)
    with BagReader(tmp_path / "garbage_analysis") as reader:
        final = plain(list(reader.messages([DIAGNOSTICS]))[-1].message)["status"][-1]
        copied = [m.data for m in reader.messages([ROTOR_STATE], decode=False)]
    assert {"key": "rejected_undecodable", "value": "3"} in final["values"]
    assert len(copied) == 1500 and sum(data.startswith(b"\x00\x01\x00\x00\xff") for data in copied) == 3


def test_gap_goes_stale_then_diagnostics_resume_with_the_data(tmp_path, capsys):
    bag = write_sim_bag(tmp_path / "gap", 4.0, truth=False, jump=(2.0, 6.0))  # no data from 2 s to 8 s
    assert main(["analyze-bag", str(bag), "--preset", "sanches2013", "--json", *NO_MARGIN]) == 0
    assert json.loads(capsys.readouterr().out)["analysis"]["gaps"] == 1
    diag = [m for _, m in read_plain(tmp_path / "gap_analysis")[DIAGNOSTICS]]
    stamps = [d["header"]["stamp"]["sec"] + 1e-9 * d["header"]["stamp"]["nanosec"] for d in diag]
    assert stamps == pytest.approx([1.0, 2.0, 3.0, 4.0, 8.0, 9.0, 9.999])  # ticks skip once the input is STALE
    inputs = [d["status"][-1]["level"] for d in diag]
    assert inputs[:3] == [diagnostics.OK] * 3 and inputs[3:5] == [diagnostics.STALE] * 2
    assert inputs[5:] == [diagnostics.WARN] * 2  # the gap is held for input_hold_s


# --- bad bags ----------------------------------------------------------------------------------

def _mcap(bag: pathlib.Path) -> pathlib.Path:
    return next(bag.glob("*.mcap"))


def _copy(sim_bag, tmp_path, name):
    target = tmp_path / name
    shutil.copytree(sim_bag, target)
    mcap = _mcap(target)
    mcap.rename(target / f"{name}_0.mcap")
    text = (target / "metadata.yaml").read_text().replace(f"{sim_bag.name}_0.mcap", f"{name}_0.mcap")
    (target / "metadata.yaml").write_text(text)
    return target


def truncated(sim_bag, tmp_path):
    bag = _copy(sim_bag, tmp_path, "truncated")
    data = _mcap(bag).read_bytes()
    _mcap(bag).write_bytes(data[:len(data) * 3 // 5])
    return bag, "not a complete MCAP file"


def corrupt(sim_bag, tmp_path):
    bag = _copy(sim_bag, tmp_path, "corrupt")
    data = bytearray(_mcap(bag).read_bytes())
    middle = len(data) * 3 // 5  # inside a later chunk: found while analysing
    data[middle:middle + 64] = bytes(range(64))
    _mcap(bag).write_bytes(bytes(data))
    return bag, "corrupt"


def not_a_bag(sim_bag, tmp_path):
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "notes.txt").write_text("not a bag\n")
    return tmp_path / "plain", "no metadata.yaml"


def without_rotor_state(sim_bag, tmp_path):
    with BagWriter(tmp_path / "truth_only") as writer:
        writer.add_topic(SIM_TRUTH, TOPICS[SIM_TRUTH].type_name)
    return tmp_path / "truth_only", f"has no {ROTOR_STATE}"


def wrong_type(sim_bag, tmp_path):
    with BagWriter(tmp_path / "strings") as writer:
        writer.add_topic(ROTOR_STATE, "std_msgs/msg/String")
        writer.write_message(ROTOR_STATE, {"data": "hello"}, 1)
    return tmp_path / "strings", "holds std_msgs/msg/String, not gr_stability_msgs/msg/RotorState"


def wrong_schema(sim_bag, tmp_path):
    definition = MessageDefinition(TOPICS[ROTOR_STATE].type_name, "float64 azimuth\nfloat64 omega\n", "")
    with BagWriter(tmp_path / "schema") as writer:
        writer.add_topic(ROTOR_STATE, definition.type_name, definition=definition)
        writer.write_message(ROTOR_STATE, {"azimuth": 1.0, "omega": 31.4}, 1)
    return tmp_path / "schema", "do not have the RotorState fields"


def no_truth_no_preset(sim_bag, tmp_path):
    return write_sim_bag(tmp_path / "anonymous", 0.2, truth=False), "give --preset NAME or --rotor YAML"


@pytest.mark.parametrize("make", [truncated, corrupt, not_a_bag, without_rotor_state, wrong_type, wrong_schema,
                                  no_truth_no_preset])
def test_bad_bags_give_one_line_and_exit_2(make, sim_bag, tmp_path, capsys):
    bag, reason = make(sim_bag, tmp_path)
    out = tmp_path / "out"
    assert main(["analyze-bag", str(bag), "-o", str(out), *NO_MARGIN]) == 2
    err = capsys.readouterr().err
    assert reason in err and err.startswith("grstab: ") and err.count("\n") == 1, err
    assert not out.exists()  # nothing half-written is left behind


def test_console_script_bad_bag_no_traceback(sim_bag, tmp_path):
    bag, reason = truncated(sim_bag, tmp_path)
    for command in (["analyze-bag", bag], ["plot", bag, "-o", tmp_path / "x.png"]):
        code, stdout, stderr = run_grstab(*command, check=False)
        assert code == 2 and reason in stderr and "Traceback" not in stderr and stderr.count("\n") == 1, stderr
    code, _, stderr = run_grstab("analyze-bag", sim_bag, "--n-h", "2", check=False)
    assert code == 2 and stderr.strip() == "grstab: n_h: must be in [4, 400], got 2"


def assert_series_equal(a, b) -> None:
    """Two :class:`grstab.report.BagSeries` field by field (arrays exactly)."""
    import dataclasses

    import numpy as np

    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, dict):
            assert x.keys() == y.keys(), f.name
            for key in x:
                if isinstance(x[key], dict):
                    for name in x[key]:
                        np.testing.assert_array_equal(x[key][name], y[key][name], err_msg=f"{f.name}.{key}.{name}")
                else:
                    for u, v in zip(x[key], y[key]):
                        np.testing.assert_array_equal(u, v, err_msg=f"{f.name}.{key}")
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


def test_series_of_the_analysis_equals_its_output_read_again(tmp_path):
    """analyze_bag's summary series (the messages as written) is what read_series reads from the output,
    for the bulk-decoded samples and for the odd ones decoded one by one."""
    from grstab.analyze import analyze_bag
    from grstab.pipeline import MonitorConfig
    from grstab.report import read_series

    bag = write_sim_bag(tmp_path / "mixed", 2.5, short_rows={100, 1700})
    config = MonitorConfig.from_parameters({"window_s": 1.0, "id_window_s": 1.0, "margin_period_s": 0.0})
    result = analyze_bag(bag, tmp_path / "out", config=config)
    assert result.input.rejected["wrong_length"] == 2
    assert_series_equal(result.series, read_series(result.output))
