"""The one ``main()`` of every node of the suite.

    def main(args=None):
        return node_main.run(SimNode, args)

``run`` handles what every node does the same way:

- ``-h`` / ``--help`` (before ``--ros-args``) prints the usage and the node's parameters (from its
  ``PARAMETERS`` table, :func:`grstab.ros.params.help_text`) and returns 0 without initialising
  ROS or creating anything; another argument outside ``--ros-args`` is a one-line error (exit 2);
- start-up errors (a parameter of the wrong type or out of range, an invalid rotor description,
  an existing bag, an unreadable file, an invalid name, an unknown parameter on the monitor) are
  logged as **one line** and return 1, never a traceback;
- once the node is built, one line of its effective non-default parameters is logged
  (:func:`grstab.ros.params.effective_line`; unknown overrides were reported while it declared
  its parameters, :func:`grstab.ros.params.check_overrides`);
- SIGINT (Ctrl-C) and SIGTERM end the spin; the node is destroyed and its ``close`` runs in
  every case (it must not use the node's ROS handles). A node with ``DRAIN_ON_STOP`` (the
  recorder) first takes what its subscriptions still hold: see :func:`spin_until_stopped`.

The node class provides ``NODE_NAME`` (its default name), ``EXECUTABLE``, ``PARAMETERS`` (a tuple
of :class:`grstab.pipeline.ParameterSpec`), ``SUMMARY`` (one line for ``--help``), optionally a
``finished`` future (spin until it completes, then ``on_finished()``), ``close(code) -> code``, and
``DRAIN_ON_STOP = True`` with a ``messages_received`` count for a node that must drain on a stop.
"""
from __future__ import annotations

import signal
import sys
import time

import rclpy
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from .params import effective_line, help_text

STARTUP_ERRORS = (ValueError, OSError, ParameterException, NameValidationException)
"""What an invalid start-up configuration raises (ValueError covers StartupError, the rotor
description, aging and excitation errors and BagError)."""

STOP_POLL_S = 0.1
"""How long one wait of a draining node's spin lasts at most: how soon a signal is seen (s)."""
DRAIN_QUIET_S = 0.5
"""A draining node is done when nothing has arrived for this long (s)..."""
DRAIN_IDLE_SPINS = 3
"""... and this many spins in a row took nothing (a starved process is not idle)."""
DRAIN_LIMIT_S = 30.0
"""A drain ends after this long in any case (s); a second SIGINT/SIGTERM ends it at once."""


def one_line(exc: BaseException) -> str:
    """``exc``'s message on one line (rclpy's name errors span three)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def spin_until_finished(node, finished) -> None:
    """Spin ``node`` on the global executor until the future ``finished`` is done (or shutdown).

    Not ``rclpy.spin_until_future_complete``: rclpy 7.1 (Jazzy) adds a wake-up done-callback to the
    future on *every* executor wake-up and keeps them all until the future completes, so a node
    that runs until stopped (gr_sim_node without ``duration_s``: 100 wake-ups/s) grew by ~1.5
    MiB/min (issue 10; tests/test_sim_leak.py). ``finished`` is completed by the node's own
    callbacks, so checking it after each one is enough."""
    executor = rclpy.get_global_executor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not finished.done():
            executor.spin_once()
    finally:
        executor.remove_node(node)


def spin_until_stopped(node) -> None:
    """Spin ``node`` until SIGINT or SIGTERM (or shutdown), then drain it: keep spinning while
    messages still arrive, so that those already delivered to its subscriptions (DDS queues them
    until they are taken: a recorder behind a 1 kHz stream holds seconds of them) are taken too.

    rclpy's own signal handler shuts the context down at once, which leaves no way to take them:
    :func:`run` initialises rclpy without it for such a node, and these handlers only set a flag
    (a node's callback is never interrupted). The drain ends when nothing has arrived for
    :data:`DRAIN_QUIET_S` over at least :data:`DRAIN_IDLE_SPINS` spins, after
    :data:`DRAIN_LIMIT_S`, or at a second signal."""
    signals = []

    def on_signal(signum, _frame):
        signals.append(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    executor = rclpy.get_global_executor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not signals:
            executor.spin_once(timeout_sec=STOP_POLL_S)
        deadline = time.monotonic() + DRAIN_LIMIT_S
        received, quiet_since, idle_spins = node.messages_received, time.monotonic(), 0
        while rclpy.ok() and len(signals) < 2 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=STOP_POLL_S)
            if node.messages_received != received:
                received, quiet_since, idle_spins = node.messages_received, time.monotonic(), 0
                continue
            idle_spins += 1
            if idle_spins >= DRAIN_IDLE_SPINS and time.monotonic() - quiet_since >= DRAIN_QUIET_S:
                break
    finally:
        executor.remove_node(node)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run(node_class, args=None) -> int:
    """Run one node of ``node_class`` (see the module docstring); returns the exit code."""
    argv = list(sys.argv if args is None else args)
    program = node_class.EXECUTABLE
    extra = remove_ros_args(args=argv)[1:]
    if "-h" in extra or "--help" in extra:
        sys.stdout.write(help_text(program, "/" + node_class.NODE_NAME, node_class.PARAMETERS,
                                   getattr(node_class, "SUMMARY", "")))
        return 0
    if extra:
        sys.stderr.write(f"{program}: unknown argument {extra[0]!r} (node options go after --ros-args; "
                         f"see {program} --help)\n")
        return 2
    logger = rclpy.logging.get_logger(node_class.NODE_NAME)  # not the node's: usable after shutdown
    drains = getattr(node_class, "DRAIN_ON_STOP", False)
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO if drains else None)
    except Exception as exc:  # noqa: BLE001  malformed --ros-args (rcl's own message)
        sys.stderr.write(f"{program}: {one_line(exc)}\n")
        return 2
    node = None
    code = 0
    try:
        node = node_class()
        node.get_logger().info(effective_line(node, node_class.PARAMETERS))
        finished = getattr(node, "finished", None)
        if drains:
            spin_until_stopped(node)
        elif finished is None:
            rclpy.spin(node)
        else:
            spin_until_finished(node, finished)
            if finished.done():
                node.on_finished()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except STARTUP_ERRORS as exc:
        logger.error(one_line(exc))
        code = 1
    except RuntimeError:
        # rclpy race: the signal handler shut the context down while spin was building its wait set
        # (RCLError "failed to initialize wait set: the given context is not valid"): a shutdown too
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()  # first: a log line after SIGINT must not go to the node's (dead) rosout
            close = getattr(node, "close", None)
            if close is not None:
                code = close(code)
        rclpy.try_shutdown()
    return code
