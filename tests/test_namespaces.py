"""Two rotors on one DDS domain: a simulator and a monitor in /rotor1 and in /rotor2 (rotor2 with
blade 2's lag damper gone), a recorder in the root namespace recording both, one in /rotor1 with
its default (relative) topics. Each monitor reports on its own rotor only; remapping moves a topic."""
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from gr_stability_msgs.msg import BladeHealth, LyapunovSpectrum
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from grstab import outputs
from grstab.bag import BagReader
from ros_helpers import DdsPeer, start_node, stop_node, wait_until

pytestmark = [pytest.mark.dds, pytest.mark.slow]

DOMAIN = 22
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
RATE_HZ = 500  # two simulators, two monitors and two recorders share 2 cores
MONITOR_ARGS = ("-p", "window_s:=3.0", "-p", "id_window_s:=3.0", "-p", "margin_period_s:=0.0",
                "-p", "lce_convergence_tol:=0.05", "-p", f"sample_rate_hz:={RATE_HZ:.1f}", "-p", "lce_decimation:=1")
DURATION_S = 10.0
SAMPLES = round(DURATION_S * RATE_HZ)


class Watcher(DdsPeer):
    def __init__(self):
        super().__init__(DOMAIN, "namespace_test_watcher")
        self.health = {"rotor1": [], "rotor2": []}
        for rotor, store in self.health.items():
            self.node.create_subscription(BladeHealth, f"/{rotor}/gr/blade_health", self.keeper(store), LATCHED)
        self.diagnostics, self.remapped_lce, self.plain_lce, self.root_health = [], [], [], []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.keeper(self.diagnostics), RELIABLE)
        self.node.create_subscription(LyapunovSpectrum, "/rotor1/gr/remapped/lce", self.keeper(self.remapped_lce),
                                      RELIABLE)
        self.node.create_subscription(LyapunovSpectrum, "/rotor1/gr/stability/lce", self.keeper(self.plain_lce),
                                      RELIABLE)
        self.node.create_subscription(BladeHealth, "/gr/blade_health", self.keeper(self.root_health), LATCHED)
        self.services = {}  # service name -> types in the graph, taken by the fixture while the nodes run
        self.start()

    def statuses(self) -> dict:
        """Latest (level, hardware_id, values) per status name, from /diagnostics."""
        out = {}
        for msg in self.snapshot(self.diagnostics):
            for s in msg.status:
                out[s.name] = (s.level[0] if isinstance(s.level, bytes) else s.level, s.hardware_id,
                               {kv.key: kv.value for kv in s.values})
        return out


@pytest.fixture(scope="module")
def two_rotors(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("namespaces")
    watcher = Watcher()
    procs = {}
    try:
        ns = lambda name: ("-r", f"__ns:=/{name}")  # noqa: E731
        procs["monitor1"] = start_node("gr_monitor", "gr_monitor_node", watcher.env, *ns("rotor1"), *MONITOR_ARGS,
                                       "-r", "gr/stability/lce:=gr/remapped/lce", log_path=tmp / "monitor1.log")
        procs["monitor2"] = start_node("gr_monitor", "gr_monitor_node", watcher.env, *ns("rotor2"), *MONITOR_ARGS,
                                       log_path=tmp / "monitor2.log")
        both = ["rotor1/gr/rotor_state", "rotor2/gr/rotor_state", "rotor1/gr/blade_health", "rotor2/gr/blade_health",
                "/diagnostics"]
        procs["recorder"] = start_node("gr_monitor", "gr_recorder_node", watcher.env, "-p", f"output_dir:={tmp}",
                                       "-p", "bag_name:=both", "-p", f"topics:={both!r}".replace('"', "'"),
                                       log_path=tmp / "recorder.log")
        procs["recorder1"] = start_node("gr_monitor", "gr_recorder_node", watcher.env, *ns("rotor1"),
                                        "-p", f"output_dir:={tmp}", "-p", "bag_name:=rotor1",
                                        log_path=tmp / "recorder1.log")
        common = ("-p", f"duration_s:={DURATION_S}", "-p", "force_std_n:=2000.0", "-p", f"rate_hz:={RATE_HZ:.1f}")
        # rotor1: its monitor and both recorders; rotor2: its monitor and the root recorder
        procs["sim1"] = start_node("gr_sim", "gr_sim_node", watcher.env, *ns("rotor1"), *common, "-p", "seed:=1",
                                   "-p", "wait_for_subscribers:=3", log_path=tmp / "sim1.log")
        procs["sim2"] = start_node("gr_sim", "gr_sim_node", watcher.env, *ns("rotor2"), *common, "-p", "seed:=2",
                                   "-p", "damping_aging:=['0','-1','0','0']", "-p", "wait_for_subscribers:=2",
                                   log_path=tmp / "sim2.log")
        for name in ("sim1", "sim2"):
            procs[name].wait(90.0)
            assert procs[name].returncode == 0, (tmp / f"{name}.log").read_text()
        # both monitors have reported on the last second of their data
        assert wait_until(lambda: all(len(watcher.snapshot(h)) >= 60 for h in watcher.health.values()), 30.0)
        wait_until(lambda: False, 2.0)  # the last reports reach the recorders
        watcher.services = dict(watcher.node.get_service_names_and_types())  # while the nodes run
        codes = {name: stop_node(proc, 20.0) for name, proc in procs.items()}
        logs = {name: (tmp / f"{name}.log").read_text() for name in procs}
        assert all(code == 0 for code in codes.values()), (codes, logs)
        yield watcher, tmp, logs
    finally:
        for proc in procs.values():
            stop_node(proc)
        watcher.close()


def test_each_monitor_reports_on_its_own_rotor(two_rotors):
    watcher, _, logs = two_rotors
    rotor1 = watcher.snapshot(watcher.health["rotor1"])[-1]
    rotor2 = watcher.snapshot(watcher.health["rotor2"])[-1]
    assert max(abs(d) for d in rotor1.damping_deviation) < 0.1, list(rotor1.damping_deviation)
    assert rotor2.damping_deviation[1] == pytest.approx(-1.0, abs=0.1), list(rotor2.damping_deviation)
    assert max(abs(rotor2.damping_deviation[k]) for k in (0, 2, 3)) < 0.1
    assert not watcher.snapshot(watcher.root_health), "nothing is published outside the namespaces"
    statuses = watcher.statuses()
    for rotor in ("rotor1", "rotor2"):
        node = f"/{rotor}/gr_monitor"
        assert {f"{node}: stability", f"{node}: input", *(f"{node}: blade {k}" for k in range(1, 5))} <= set(statuses)
        assert {statuses[f"{node}: {task}"][1] for task in ("stability", "input", "blade 2")} == {rotor}
        # one stream each: a monitor that also got the other rotor's samples would reject the
        # interleaved stamps (stamp_not_increasing) and count more than its own samples
        values = statuses[f"{node}: input"][2]
        assert sum(int(v) for k, v in values.items() if k.startswith("rejected_")) == 0, values
        assert int(values["accepted"]) == SAMPLES, values
    assert statuses["/rotor1/gr_monitor: blade 2"][0] == 0  # OK
    assert statuses["/rotor2/gr_monitor: blade 2"][0] == 2  # ERROR: damper lost
    assert "Traceback" not in "".join(logs.values())


def test_remapping_moves_a_topic(two_rotors):
    watcher, _, _ = two_rotors
    assert len(watcher.snapshot(watcher.remapped_lce)) >= 50
    assert watcher.snapshot(watcher.plain_lce) == []


def test_a_root_recorder_records_both_rotors_and_a_namespaced_one_its_own(two_rotors):
    _, tmp, _ = two_rotors
    with BagReader(tmp / "both") as bag:
        counts = {name: t.message_count for name, t in bag.topics.items()}
        assert set(counts) == {"/rotor1/gr/rotor_state", "/rotor2/gr/rotor_state", "/rotor1/gr/blade_health",
                               "/rotor2/gr/blade_health", "/diagnostics"}
        assert counts["/rotor1/gr/rotor_state"] == counts["/rotor2/gr/rotor_state"] == SAMPLES
        names = {s.name for m in bag.messages("/diagnostics") for s in m.message.status}
        assert {"/rotor1/gr_monitor: stability", "/rotor2/gr_monitor: stability"} <= names
    with BagReader(tmp / "rotor1") as bag:
        expected = {outputs.TOPICS[key].resolved("/rotor1") for key in outputs.RECORDED_TOPICS} - {
            "/rotor1/gr/stability/lce"}  # remapped away
        assert set(bag.topics) == expected, set(bag.topics)
        assert bag.topics["/rotor1/gr/stability/margin"].message_count == 0  # margin_period_s 0: no checks
        assert bag.topics["/rotor1/gr/rotor_state"].message_count == SAMPLES
        truth = next(iter(bag.messages("/rotor1/gr/sim/truth"))).message
        assert list(truth.damping_deviation) == [0.0] * 4  # rotor1's own simulator, not rotor2's


def test_each_monitor_offers_its_services_under_its_name(two_rotors):
    watcher, _, _ = two_rotors
    offered = watcher.services
    for rotor in ("rotor1", "rotor2"):
        for key in outputs.MONITOR_SERVICES:
            service = outputs.SERVICES[key]
            name = service.resolved(f"/{rotor}/gr_monitor")
            assert name == f"/{rotor}/gr_monitor/{key.rsplit('/', 1)[1]}"
            assert offered.get(name) == [service.type_name], (name, sorted(offered))
    assert not [name for name in offered if name.startswith("/gr_monitor/")]  # none in the root namespace
