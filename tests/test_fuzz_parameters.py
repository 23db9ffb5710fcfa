"""Property-based fuzzing of the nodes' run-time parameter changes (issue: hardening), in process.

Random batches of values, of the right type and of wrong ones (NaN, infinities, huge numbers,
out-of-range, empty and garbage strings, lists where a number belongs), set atomically on a
monitor, a simulator and a recorder node, as ``ros2 param set`` / ``ros2 param load`` would.

Invariants: no exception escapes ``set_parameters_atomically``; a rejected batch has a one-line
reason and changes nothing (the parameters and what the node runs on); an accepted batch is what
the node reads back and runs on (the monitor's :class:`grstab.pipeline.MonitorConfig`); after the
fuzzing the node still works (the monitor takes samples and reports).
"""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grstab.pipeline import ParameterSpec
from ros_helpers import isolated_ros_env

DOMAIN_ID = 41

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -1.0, 1e300, -1e-300, 0.5]))
garbage = st.one_of(numbers, st.integers(-2**63, 2**63 - 1), st.booleans(), st.text(max_size=20),
                    st.lists(st.text(max_size=8), max_size=5), st.lists(st.floats(), min_size=1, max_size=3))
profiles = st.lists(st.sampled_from(["0", "0.1", "drift:start=1,rate=-0.01", "step:t=0,value=-1", "step:t=x",
                                     "nan", "drift:rate=1e309", ""]), max_size=6)


def value_for(spec: ParameterSpec):
    """A value for ``spec``: mostly of its type (inside and outside its range), sometimes anything."""
    default = spec.default
    if isinstance(default, bool):
        typed = st.booleans()
    elif isinstance(default, int):
        low = int(spec.low) if spec.low is not None else -10
        high = int(spec.high) if spec.high is not None else 10
        typed = st.one_of(st.integers(low, high), st.integers(-2**63, 2**63 - 1))
    elif isinstance(default, float):
        low = spec.low if spec.low is not None else -10.0
        high = spec.high if spec.high is not None else 10.0
        typed = st.one_of(st.floats(low, high), numbers)
    elif isinstance(default, str):
        typed = st.one_of(st.sampled_from(tuple(spec.choices) or (default,)), st.text(max_size=20))
    elif isinstance(default, (list, tuple)):
        typed = st.one_of(profiles, st.lists(st.text(max_size=8), max_size=5))
    else:  # declared without a value (typed only)
        typed = garbage
    return st.one_of(typed, typed, typed, garbage)


def batches(specs):
    names = [s.name for s in specs]
    by_name = {s.name: s for s in specs}
    return st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True).flatmap(
        lambda chosen: st.tuples(*[st.tuples(st.just(n), value_for(by_name[n])) for n in chosen]))


def equal(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return list(a) == list(b) if isinstance(a, (list, tuple)) or hasattr(a, "tolist") else a == b


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    """rclpy's default context on an own domain (the nodes take no context argument); the
    recorder writes its bag into a temporary directory."""
    bags = tmp_path_factory.mktemp("bags")
    with pytest.MonkeyPatch.context() as mp:
        for key, value in isolated_ros_env(DOMAIN_ID).items():
            mp.setenv(key, value)
        rclpy.init(args=["--ros-args", "-p", f"gr_recorder:output_dir:={bags}"], domain_id=DOMAIN_ID)
        yield
        rclpy.try_shutdown()


def set_atomically(node, batch):
    """Set ``batch`` ((name, value) pairs) at once; returns (result, the values before)."""
    names = [name for name, _ in batch]
    before = {name: value_of(node, name) for name in names}
    try:
        parameters = [Parameter(name, value=value) for name, value in batch]
    except (TypeError, ValueError, OverflowError):
        return None, before  # not a ROS parameter value at all: nothing reaches the node
    return node.set_parameters_atomically(parameters), before


def value_of(node, name):
    """The parameter's value; None for one declared by type only and not set yet (an empty
    array default cannot be declared: rclpy reads [] as a byte array)."""
    return node.get_parameter_or(name).value


def check_result(node, batch, result, before) -> None:
    if result is None:
        return
    if result.successful:
        for name, value in batch:
            assert equal(value_of(node, name), value), name
    else:
        assert result.reason and "\n" not in result.reason.strip(), result.reason
        for name, _ in batch:
            assert equal(value_of(node, name), before[name]), f"{name} changed by a rejected batch"


def node_fixture(module: str, cls: str):
    @pytest.fixture(scope="module")
    def fixture(ros):
        node = getattr(__import__(module, fromlist=[cls]), cls)()
        yield node
        node.destroy_node()
    return fixture


monitor = node_fixture("gr_monitor.monitor_node", "MonitorNode")
simulator = node_fixture("gr_sim.sim_node", "SimNode")
recorder = node_fixture("gr_monitor.recorder_node", "RecorderNode")
FUZZ = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                       HealthCheck.function_scoped_fixture])


def writable(specs):
    return [s for s in specs if not s.read_only]


def fuzz_parameters(node, specs, state=lambda: None, check=lambda state, result: None) -> None:
    """Random batches of ``specs`` set atomically on ``node``; the common invariants, then
    ``check(state before, result)`` (``state()`` snapshots what the node runs on)."""
    @FUZZ
    @given(batches(specs))
    def fuzz(batch):
        running = state()
        result, before = set_atomically(node, batch)
        check_result(node, batch, result, before)
        check(running, result)

    fuzz()


def test_monitor_parameters(monitor):
    from gr_monitor.monitor_node import PARAMETERS
    from grstab.pipeline import PARAMETERS as PIPELINE_PARAMETERS

    pipeline_names = {s.name for s in PIPELINE_PARAMETERS}

    def config_follows(config, result):
        if result is not None and not result.successful:
            assert monitor.pipeline.config == config, "a rejected batch changed the running configuration"
        running = monitor.pipeline.config.parameters()
        for name in pipeline_names & set(running):
            assert equal(monitor.get_parameter(name).value, running[name]), f"{name}: parameter and config disagree"

    fuzz_parameters(monitor, PARAMETERS, lambda: monitor.pipeline.config, config_follows)
    # still a working monitor: samples go in, a report comes out
    from grstab.pipeline import SampleBatch
    from grstab.simulate import RotorSimulator
    s = RotorSimulator(monitor.pipeline.rotor, 1e-3, seed=3).step(2000)
    accepted = monitor.pipeline.accepted
    monitor.pipeline.ingest(SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured))
    assert monitor.pipeline.accepted > accepted and monitor.pipeline.statuses()


def test_simulator_parameters(simulator):
    from gr_sim.sim_node import PARAMETERS

    fuzz_parameters(simulator, writable(PARAMETERS))
    time_before = simulator.sim.time
    simulator.sim.step(100)  # still steps, with whatever was accepted
    assert simulator.sim.time > time_before and np.isfinite(simulator.sim.state).all()


def test_recorder_parameters(recorder):
    from gr_monitor.recorder_node import PARAMETERS

    fuzz_parameters(recorder, writable(PARAMETERS))
