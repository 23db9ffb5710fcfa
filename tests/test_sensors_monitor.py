"""The monitor on real instrumentation: absent channels are recognised (never zeros), the lag
rates and accelerations are estimated (grstab.estimate), and on ``minimal`` sensors a failed
damper and a +10 % stiffness change are identified on the right blade."""
import math

import numpy as np
import pytest

from grstab.aging import parse_blade_profiles
from grstab.estimate import ChannelReconstruction, channel_presence, checkable_values
from grstab.identify import SlidingWindowIdentifier
from grstab.pipeline import HealthReport, MonitorConfig, MonitorPipeline, SampleBatch
from grstab.presets import hammond1974, sanches2013
from grstab.sensors import PRESETS
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, RotorSimulator

ROTOR = sanches2013()
DT = 1e-3


def simulate(sensors, stiffness=("0",), damping=("0",), seconds=14.0, seed=4):
    state0 = np.zeros(ROTOR.n_states)
    state0[2] = 0.01
    sim = RotorSimulator(ROTOR, DT, excitation=DEFAULT_EXCITATION, sensors=sensors, seed=seed, initial_state=state0,
                         stiffness_aging=parse_blade_profiles(list(stiffness), 4),
                         damping_aging=parse_blade_profiles(list(damping), 4))
    out = sim.step(int(round(seconds / DT)))
    return SampleBatch.from_measured(out.time, out.measured_azimuth, out.measured_omega, out.measured)


def monitor(batch, sensors="minimal", **config):
    cfg = MonitorConfig(margin_period_s=0.0, sensor_delay_s=PRESETS[sensors].anti_alias_delay_s(DT), **config)
    pipeline = MonitorPipeline(ROTOR, cfg)
    reports = pipeline.ingest(batch)
    health = [r for r in reports if isinstance(r, HealthReport)]
    return pipeline, health[-1].result


def test_absent_channels_are_told_from_corrupted_ones():
    q = np.zeros((3, 6))
    qd = np.full((3, 6), np.nan)
    qdd = np.zeros((3, 6))
    qd[1, 3] = 0.1  # one element of a channel: a corrupted sample, not an absent channel
    qdd[2, :2] = np.nan  # no hub acceleration: the identification needs it, so a bad sample
    presence = channel_presence(q, qd, qdd)
    assert presence[:, 3].tolist() == [False, True, False]
    assert presence[:, 4].tolist() == [True, True, False]
    checked = checkable_values(q, qd, qdd)
    assert np.isnan(checked[1]).any() and not np.isnan(checked[0]).any() and np.isnan(checked[2]).any()


def test_minimal_input_failed_damper_on_the_right_blade():
    batch = simulate("minimal", damping=("0", "0", "step:t=5,value=-1", "0"))
    pipeline, result = monitor(batch)
    assert pipeline.accepted == len(batch) and sum(pipeline.rejected.values()) == 0, "empty channels are not rejected"
    assert result.damping_deviation[2] == pytest.approx(-1.0, abs=0.03)
    others = np.delete(np.arange(4), 2)
    assert np.all(np.abs(result.damping_deviation[others]) < 4 * result.damping_std[others] + 0.02)
    statuses = {s.name.rsplit(": ", 1)[-1]: s for s in pipeline.statuses()}
    assert statuses["blade 3"].level == 2 and "damper lost" in statuses["blade 3"].message
    assert all(statuses[f"blade {k}"].level == 0 for k in (1, 2, 4))
    values = dict(statuses["input"].values)
    assert values["channels_measured"] == "lag_angle, hub_acceleration"
    assert "lag_rate" in values["channels_estimated"] and "lag_acceleration" in values["channels_estimated"]
    assert values["channels_absent"] == "hub_displacement, hub_velocity, lag_rate, lag_acceleration"
    assert values["identification_input"] == "lag angles and hub accelerations, prefiltered"


def test_minimal_input_stiffness_change_on_the_right_blade():
    batch = simulate("minimal", stiffness=("0", "0.1", "0", "0"))
    _, result = monitor(batch)
    assert result.stiffness_deviation[1] == pytest.approx(0.1, abs=0.01)
    z = np.abs(result.stiffness_deviation) / result.stiffness_std
    assert int(np.argmax(z)) == 1 and np.all(np.abs(result.stiffness_deviation[[0, 2, 3]]) < 0.01)


@pytest.mark.parametrize("sensors, change", [("minimal", -0.1), ("typical", -0.1), ("typical", 0.1)])
def test_stiffness_change_on_the_right_blade_at_the_presets_settings(sensors, change):
    """The monitor as grstab.sensors.monitor_settings configures it for the preset (on typical the
    measured lag rate and acceleration fused with the angle) finds a -10 % or +10 % stiffness on
    blade 3 and nothing on the others."""
    from grstab.sensors import monitor_settings

    batch = simulate(sensors, stiffness=("0", "0", str(change), "0"), seed=5)
    pipeline = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0, **monitor_settings(sensors)))
    result = [r for r in pipeline.ingest(batch) if isinstance(r, HealthReport)][-1].result
    assert result.stiffness_deviation[2] == pytest.approx(change, abs=0.01)
    z = np.abs(result.stiffness_deviation) / result.stiffness_std
    assert int(np.argmax(z)) == 2 and np.all(np.abs(result.stiffness_deviation[[0, 1, 3]]) < 0.01)
    if sensors == "typical":
        statuses = {st.name.rsplit(": ", 1)[-1]: st for st in pipeline.statuses()}
        assert "fused with lag_rate" in dict(statuses["input"].values)["channels_estimated"]


def test_absent_channel_is_never_read_as_zero():
    """The same motion with its rates and accelerations measured as zeros is a rotor whose
    equations do not hold (residual outliers, nonsense deviations); published empty, the monitor
    estimates them and identifies the nominal rotor."""
    batch = simulate("minimal", seconds=8.0)
    zeros = SampleBatch(batch.stamps, batch.azimuth, batch.omega, np.nan_to_num(batch.q), np.nan_to_num(batch.qd),
                        np.nan_to_num(batch.qdd))
    _, as_zero = monitor(zeros)
    _, absent = monitor(batch)
    assert np.all(np.abs(absent.stiffness_deviation) < 0.02) and np.all(np.abs(absent.damping_deviation) < 0.1)
    assert np.max(np.abs(as_zero.stiffness_deviation)) > 0.5 or np.max(np.abs(as_zero.damping_deviation)) > 0.5


def test_append_stages_empty_arrays_as_absent():
    pipeline = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0))
    nan2 = [math.nan, math.nan]
    pipeline.append(0.0, 0.1, ROTOR.omega_nominal, [0.001] * 4, [], [], nan2, nan2, [0.01, 0.0])
    pipeline.append(0.001, 0.13, ROTOR.omega_nominal, [0.001] * 4, [], [0.0] * 3, nan2, nan2, [0.01, 0.0])
    pipeline.process()
    assert pipeline.accepted == 1 and pipeline.rejected["wrong_length"] == 1


def test_prefilter_is_exact_on_noise_free_data():
    """Ideal sensors without noise, the rotor set moving from rest by the hub force: the
    prefiltered blade equations hold to the prefilter's discretisation (deviations to 2e-5 in dK,
    3.5e-5 in dC: the window mean's, 3e-5 on blades 2 and 4, is reported there since the
    covariance holds for the correlated discretisation error and no longer makes a noise-free
    rate significant, which had picked the trend's value, 6e-6; the filters are prewarped to be
    exact at the lag frequency: plain bilinear filters are off by 3e-5 in dK and 4e-5 in dC). It fails with the hub force held between samples (the simulator up to
    60e611f), whose hub acceleration jumped at every sample: dC is then off by more than 5e-4. A large initial
    lag is left out on purpose: its free response starts the filters with a transient that the
    settling time damps to 1e-3, not to this tolerance (3e-4 in dK from an initial 0.01 rad)."""
    sensors = PRESETS["ideal"].with_noise_std({c: 0.0 for c in PRESETS["ideal"].channels})
    sim = RotorSimulator(ROTOR, DT, excitation=DEFAULT_EXCITATION, sensors=sensors, seed=1,
                         stiffness_aging=parse_blade_profiles(["0.05", "0", "-0.05", "0"], 4),
                         damping_aging=parse_blade_profiles(["0", "-0.3", "0", "0.2"], 4))
    out = sim.step(8000)
    batch = SampleBatch.from_measured(out.time, out.measured_azimuth, out.measured_omega, out.measured)
    reconstruction = ChannelReconstruction(ROTOR, 1000.0, prefilter_always=True)
    identifier = SlidingWindowIdentifier(ROTOR, 10.0)
    used = reconstruction.process(batch)
    ident = used.identification
    identifier.update(ident.stamps, ident.azimuth, ident.omega, ident.q, ident.qd, ident.qdd)
    result = identifier.estimate()
    print(f"noise-free prefilter error: dK {np.abs(result.stiffness_deviation - [0.05, 0, -0.05, 0]).max():.1e}, "
          f"dC {np.abs(result.damping_deviation - [0, -0.3, 0, 0.2]).max():.1e}")
    assert np.allclose(result.stiffness_deviation, [0.05, 0, -0.05, 0], atol=2e-5)
    assert np.allclose(result.damping_deviation, [0, -0.3, 0, 0.2], atol=3.5e-5)
    assert len(ident) < len(batch) / 9, "decimated"


def test_saturated_dampers_without_lag_rate_pause_the_identification():
    rotor = hammond1974().with_damper("saturated", cl_ratio=0.2)
    reconstruction = ChannelReconstruction(rotor, 1000.0)
    n = rotor.n_dof
    chunk = SampleBatch(np.arange(5) * DT, np.zeros(5), np.full(5, rotor.omega_nominal), np.zeros((5, n)),
                        np.full((5, n), np.nan), np.zeros((5, n)))
    used = reconstruction.process(chunk)
    assert used.identification is None
    assert reconstruction.channels()["identification_input"] == "paused: saturated dampers need a measured lag_rate"
    # with the rates measured but the prefilter asked for (id_input: lag_angle, as on typical sensors)
    always = ChannelReconstruction(rotor, 1000.0, prefilter_always=True)
    measured = SampleBatch(chunk.stamps, chunk.azimuth, chunk.omega, chunk.q, np.zeros((5, n)), chunk.qdd)
    assert always.process(measured).identification is None
    assert "only from the measured lag_rate and lag_acceleration, which id_input: lag_angle does not use" in \
        always.channels()["identification_input"]



@pytest.mark.slow
def test_saturated_dampers_fading_on_minimal_sensors_are_seen_by_the_growth_and_never_read_ok():
    """hammond1974's saturated dampers drift -2 %/s from 10 s (the detection benchmark's
    saturated-damper run: the linearised onset at 42 s, the dampers gone at 60 s). On minimal
    sensors they are not identified, so only the measured motion tells: OK before the onset,
    ERROR "diverging" while the motion grows, then ERROR with the lag angles at the sensors' full
    scale (15 deg), never OK again. Before the held-growth rule the level went back to "stable:
    margin 64 %" once the growth stopped at full scale (the LCE and margins of the paused
    identification's nominal rotor)."""
    from grstab.aging import Constant, Drift
    from grstab.sensors import monitor_settings
    rotor = hammond1974().with_damper("saturated", cl_ratio=1.0)
    drift = tuple(Drift(start=10.0, rate=-0.02) for _ in range(4))
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    sim = RotorSimulator(rotor, DT, damping_aging=drift, stiffness_aging=(Constant(0.0),) * 4,
                         excitation=DEFAULT_EXCITATION, sensors="minimal", seed=1, initial_state=state0)
    pipeline = MonitorPipeline(rotor, MonitorConfig(**monitor_settings("minimal", DT)))
    levels = []
    for _ in range(85):
        out = sim.step(1000)
        pipeline.ingest(SampleBatch.from_measured(out.time, out.measured_azimuth, out.measured_omega, out.measured))
        stability = pipeline.statuses()[0]
        levels.append((float(out.time[-1]), stability.level, stability.message))
    assert all(level == 0 for t, level, _ in levels if 30.0 <= t <= 42.0)
    diverging = [t for t, level, message in levels if level == 2 and "diverging" in message]
    assert diverging and diverging[0] > 42.0
    after = [(level, message) for t, level, message in levels if t > diverging[-1]]
    assert after and all(level == 2 for level, _ in after)
    assert "full scale (clipped)" in after[-1][1]

def test_analyze_bag_of_minimal_sensors(tmp_path):
    """A bag recorded from minimal sensors (empty lag rate and acceleration arrays, NaN hub
    displacement and velocity) is analysed offline like online: nothing rejected, blade 3's lost
    damper found."""
    from grstab.analyze import analyze_bag
    from grstab.bag import BagWriter
    from grstab.outputs import ROTOR_STATE, TOPICS, header_fields
    from grstab.sensors import channel_slices

    state0 = np.zeros(ROTOR.n_states)
    state0[2] = 0.01
    sim = RotorSimulator(ROTOR, DT, excitation=DEFAULT_EXCITATION, sensors="minimal", seed=4, initial_state=state0,
                         damping_aging=parse_blade_profiles(["0", "0", "-1", "0"], 4))
    out = sim.step(9000)
    slices = channel_slices(ROTOR.n_blades)
    bag = tmp_path / "minimal"
    with BagWriter(bag) as writer:
        writer.add_topic(ROTOR_STATE, TOPICS[ROTOR_STATE].type_name, offered_qos_profiles=(TOPICS[ROTOR_STATE].qos,))
        for i, t in enumerate(out.time):
            msg = {"header": header_fields(t), "azimuth": out.measured_azimuth[i], "omega": out.measured_omega[i]}
            for name, where in slices.items():
                values = out.measured[i, where]
                msg[name] = [] if name.startswith("lag") and np.isnan(values).all() else values
            writer.write_message(ROTOR_STATE, msg, round(t * 1e9))
    config = MonitorConfig(margin_period_s=0.0, sensor_delay_s=PRESETS["minimal"].anti_alias_delay_s(DT))
    result = analyze_bag(bag, tmp_path / "analysis", rotor=ROTOR, config=config)
    assert result.input.accepted == 9000 and sum(result.input.rejected.values()) == 0, result.input
    damping = result.series.health_dc[-1]
    assert damping[2] < -0.9 and np.all(np.abs(damping[[0, 1, 3]]) < 0.1), damping
