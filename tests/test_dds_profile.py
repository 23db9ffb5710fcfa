"""The loopback Fast DDS profile (dds/fastdds_localhost.xml, docs/security.md): with it a node binds
its UDP sockets on 127.0.0.1 only; without it (localhost discovery alone) it binds 0.0.0.0; and
publish/subscribe still works with it.

The sockets are read from ``/proc/<pid>/net/udp`` and ``udp6`` (the entries whose inode is one of
the process's file descriptors), so no ``ss`` is needed."""
import os
import pathlib
import socket

import pytest
from gr_stability_msgs.msg import RotorState
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ros_helpers import DDS_PROFILE, DdsPeer, isolated_ros_env, start_node, stop_node, wait_until

pytestmark = pytest.mark.dds

ROOT = pathlib.Path(__file__).resolve().parents[1]
LOOPBACK = {"127.0.0.1", "::1"}


def udp_bindings(pid: int) -> set[tuple[str, int]]:
    """(local address, port) of every UDP socket the process holds."""
    inodes = set()
    for fd in pathlib.Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    found = set()
    for family, table in ((socket.AF_INET, "udp"), (socket.AF_INET6, "udp6")):
        try:
            lines = pathlib.Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[9] not in inodes:
                continue
            address, port = fields[1].split(":")
            raw = bytes.fromhex(address)  # host byte order, in 32-bit words
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            found.add((socket.inet_ntop(family, raw), int(port, 16)))
    return found


def node_bindings(env: dict, tmp_path: pathlib.Path, name: str) -> set[tuple[str, int]]:
    """Start gr_sim_node with ``env``, wait until its participant has bound its sockets, return them."""
    proc = start_node("gr_sim", "gr_sim_node", env, log_path=tmp_path / f"{name}.log")
    try:
        # the participant binds its discovery and user ports (2 unicast ports at least) at start-up
        assert wait_until(lambda: proc.poll() is None and len(udp_bindings(proc.pid)) >= 2, 30.0), \
            (tmp_path / f"{name}.log").read_text()
        wait_until(lambda: False, 1.0)  # any late socket (send sockets) as well
        return udp_bindings(proc.pid)
    finally:
        stop_node(proc)


def test_the_profile_is_a_default_participant_profile_of_loopback_transports():
    text = DDS_PROFILE.read_text()
    assert DDS_PROFILE.parent == ROOT / "dds"
    assert 'is_default_profile="true"' in text and "<useBuiltinTransports>false</useBuiltinTransports>" in text
    assert '<interface name="127.0.0.1"/>' in text and "<type>SHM</type>" in text
    env = isolated_ros_env(81)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(DDS_PROFILE)
    # rmw_fastrtps_cpp adds an unrestricted UDPv4 transport of its own with the LOCALHOST range:
    # the profile alone defines the transports only with SYSTEM_DEFAULT (and no ROS_LOCALHOST_ONLY)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT" and "ROS_LOCALHOST_ONLY" not in env


def test_with_the_profile_a_node_binds_loopback_only(tmp_path):
    bound = node_bindings(isolated_ros_env(81), tmp_path, "with_profile")
    assert bound, "no UDP socket at all"
    outside = {b for b in bound if b[0] not in LOOPBACK}
    assert not outside, f"bound outside loopback: {sorted(outside)} (all: {sorted(bound)})"


def test_without_the_profile_localhost_discovery_still_binds_every_interface(tmp_path):
    """What the profile is for: localhost discovery alone leaves sockets on 0.0.0.0 (if this starts
    failing, the middleware restricts itself and the profile may no longer be needed)."""
    env = isolated_ros_env(82)
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(name, None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    bound = node_bindings(env, tmp_path, "without_profile")
    assert any(address in ("0.0.0.0", "::") for address, _ in bound), sorted(bound)


def test_publish_subscribe_works_with_the_profile(tmp_path):
    peer = DdsPeer(83, "dds_profile_listener")
    states = []
    peer.node.create_subscription(RotorState, "/gr/rotor_state", peer.keeper(states),
                                  QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    peer.start()
    assert peer.env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(DDS_PROFILE)
    proc = start_node("gr_sim", "gr_sim_node", peer.env, log_path=tmp_path / "sim.log")
    try:
        assert wait_until(lambda: len(peer.snapshot(states)) >= 200, 30.0), (tmp_path / "sim.log").read_text()
        assert not {b for b in udp_bindings(proc.pid) if b[0] not in LOOPBACK}
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in peer.snapshot(states)]
        assert stamps == sorted(stamps)
    finally:
        stop_node(proc)
        peer.close()
