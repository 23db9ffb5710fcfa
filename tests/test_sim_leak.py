"""gr_sim_node's publishing path keeps no memory per published sample (issue 10: +1.55 MiB/min,
~26 B per sample at 1 kHz, reported by an adversarial trial's 9-minute soak).

The node runs in this process (``SimNode`` on the default context, unpaced) and publishes to a
keep_all reader in another process (like the monitor or the recorder). The test counts what stays allocated per published sample, not RSS and not time:
Python heap blocks (``sys.getallocatedblocks``) and the bytes malloc has handed out and not got
back (``mallinfo2``: every arena, including the middleware's threads).

The keep_all writer history has to fill up first: when a reader falls behind, the writer keeps
every unacknowledged sample (up to the middleware's resource limits) and its sample pool grows to
that size once; that is bounded and looks like a leak in a short RSS trace. So the reader is held
still (SIGSTOP) until the simulator is blocked by back-pressure (``_publish_state``'s retry path has run),
then released; only after that is anything counted, over normal publishing and a second stall.
"""
import ctypes
import gc
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from ros_helpers import isolated_ros_env, stop_node, wait_until

pytestmark = pytest.mark.dds

DOMAIN_ID = 86
MEASURED_SAMPLES = 30_000
LEAK_BYTES_PER_SAMPLE = 26  # what the trial saw; the bound below is a fifth of it


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                     "fsmblks", "uordblks", "fordblks", "keepcost")]


def malloc_in_use() -> int:
    """Bytes allocated by malloc and not freed (small-block arenas + mmap'd blocks), all arenas."""
    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = _MallInfo2
    info = libc.mallinfo2()
    return info.uordblks + info.hblkhd


# A keep_all reliable reader of /gr/rotor_state in its own process (like the monitor or the recorder)
# that only counts; SIGSTOP holds it still (it stops acknowledging: back-pressure), SIGCONT releases it.
READER = """
import rclpy
from gr_stability_msgs.msg import RotorState
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
rclpy.init()
node = rclpy.create_node("sim_leak_reader")
node.create_subscription(RotorState, "/gr/rotor_state", lambda msg: None,
                         QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


@pytest.fixture
def sim_with_reader():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from gr_sim.sim_node import SimNode

    env = isolated_ros_env(DOMAIN_ID)
    reader = subprocess.Popen([sys.executable, "-c", READER], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    saved = dict(os.environ)
    os.environ.update(env)  # the loopback profile and the discovery settings are read at init
    rclpy.init(args=["--ros-args", "-p", "real_time:=false", "-p", "time_scale:=0.0",
                     "-p", "wait_for_subscribers:=1"], domain_id=DOMAIN_ID)
    node = SimNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        yield node, executor, reader
    finally:
        reader.send_signal(signal.SIGCONT)
        stop_node(reader)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(saved)


def published(node) -> int:
    return round(node.sim.time * node.rate_hz)


def spin_until(executor, predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if predicate():
            return True
    return False


def stall(node, executor, reader) -> None:
    """Hold the reader until the simulator's writes block (the retry path runs), then release it.

    The blocked simulator retries inside its timer callback, so ``spin_once`` does not return
    while the reader is held: a watcher thread releases it as soon as a write has blocked. (Held
    longer than the participant lease, 20 s by default, the reader would be dropped from the
    match, the writes would go through without it and the next stall would find no reader.)"""
    before = node._stalled_writes
    blocked = threading.Event()

    def release_when_blocked():
        wait_until(lambda: node._stalled_writes > before, 180.0, 0.01)  # an int read across threads
        blocked.set()
        reader.send_signal(signal.SIGCONT)

    watcher = threading.Thread(target=release_when_blocked, daemon=True)
    reader.send_signal(signal.SIGSTOP)
    watcher.start()
    try:
        # (a loaded machine slows the simulator down: give the writer history time to fill)
        assert spin_until(executor, blocked.is_set, 180.0), "no back-pressure"
    finally:
        watcher.join(180.0)
        reader.send_signal(signal.SIGCONT)
    assert node.state_pub.get_subscription_count() == 1, "the reader was dropped from the match"


def test_publishing_keeps_nothing_per_sample(sim_with_reader):
    node, executor, reader = sim_with_reader
    assert spin_until(executor, lambda: published(node) > 2000, 60.0), "the simulator did not start"
    stall(node, executor, reader)  # the writer history reaches its limit: its pool is at full size
    start_samples = published(node)
    assert spin_until(executor, lambda: published(node) >= start_samples + 5000, 120.0)  # settle after the stall

    gc.collect()
    blocks0, bytes0, samples0 = sys.getallocatedblocks(), malloc_in_use(), published(node)
    assert spin_until(executor, lambda: published(node) >= samples0 + MEASURED_SAMPLES // 2, 120.0)
    stall(node, executor, reader)  # the retry path again, inside the measurement
    assert spin_until(executor, lambda: published(node) >= samples0 + MEASURED_SAMPLES, 120.0)
    gc.collect()
    samples = published(node) - samples0
    blocks = sys.getallocatedblocks() - blocks0
    grown = malloc_in_use() - bytes0

    assert node._stalled_writes >= 2 and reader.poll() is None
    # one leaked Python object per sample would be >= 1 block per sample
    assert blocks < 0.02 * samples, f"{blocks} Python heap blocks more after {samples} samples"
    assert grown < LEAK_BYTES_PER_SAMPLE / 5 * samples, \
        f"malloc in use grew by {grown} B over {samples} samples ({grown / samples:.1f} B per sample)"


def rclpy_wake_callbacks() -> int:
    """Live wake-up lambdas of rclpy's spin_once_until_future_complete (each holds a cell and a tuple)."""
    gc.collect()
    return sum(1 for o in gc.get_objects() if type(o).__name__ == "function"
               and "spin_once_until_future_complete" in getattr(o, "__qualname__", ""))


def settled_heap_blocks(reads: int = 20, interval_s: float = 0.05) -> int:
    """Python heap blocks while another thread runs: the least of reads over a second, so that
    samples a catching-up simulator holds in flight at one instant are not counted as kept (a
    leak stays). On a loaded machine five reads over 0.25 s all saw a batch in flight: 0.56
    blocks per sample more, against the 0.1 allowed."""
    counts = []
    for _ in range(reads):
        gc.collect()
        counts.append(sys.getallocatedblocks())
        time.sleep(interval_s)
    return min(counts)


def test_spinning_until_finished_keeps_nothing_per_wake_up():
    """The cause of issue 10's leak: the node is spun until its ``finished`` future completes, and
    rclpy's ``spin_until_future_complete`` adds a callback to that future on every wake-up (100 per
    second at the 10 ms tick) and keeps them until it completes: ~1.5 MiB/min for a node without
    ``duration_s``. ``node_main.spin_until_finished`` (what every node's main spins with) must not."""
    import rclpy

    from grstab.ros import node_main
    from gr_sim.sim_node import SimNode

    env = isolated_ros_env(DOMAIN_ID + 1)
    saved = dict(os.environ)
    os.environ.update(env)
    rclpy.init(args=["--ros-args", "-p", "real_time:=false", "-p", "time_scale:=1.0", "-p", "duration_s:=12.0"],
               domain_id=DOMAIN_ID + 1)
    node = SimNode()
    spinner = threading.Thread(target=node_main.spin_until_finished, args=(node, node.finished), daemon=True)
    try:
        spinner.start()
        assert wait_until(lambda: node.sim.time >= 2.0, 60.0, 0.1), "the simulator did not start"
        callbacks0, blocks0, samples0 = rclpy_wake_callbacks(), settled_heap_blocks(), published(node)
        assert wait_until(lambda: node.sim.time >= 7.0, 60.0, 0.1)
        callbacks = rclpy_wake_callbacks()
        assert not node.finished.done()  # measured while the spinner still waits (settling reads take 1 s)
        blocks, samples = settled_heap_blocks(), published(node)
        samples -= samples0
        assert callbacks - callbacks0 <= 1, f"{callbacks - callbacks0} wake-up callbacks more after {samples} samples"
        assert blocks - blocks0 < 0.1 * samples, f"{blocks - blocks0} Python heap blocks more after {samples} samples"
        spinner.join(60.0)
        assert node.finished.done() and not spinner.is_alive()  # and it still returns when finished
    finally:
        node.finished.set_result(True) if not node.finished.done() else None
        spinner.join(10.0)
        node.destroy_node()
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(saved)
