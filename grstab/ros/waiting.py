"""Waiting is never silent: what a node that waits logs, and what it says it has.

A node that holds back until something happens (the simulator and the player until their topics
have ``wait_for_subscribers`` subscribers: :class:`SubscriberWait`; the monitor until its first
rotor-state message, the recorder until its topics have publishers) keeps a :class:`WaitLog`
and calls :meth:`WaitLog.waiting` from the timer that checks. The line -- what it waits for and
what it has so far -- is logged once the wait has lasted ``grace_s``, again whenever what it has
changes, and every ``period_s`` (:data:`WAIT_LOG_PERIOD_S`) meanwhile, on the steady clock (sim
time may stand still while waiting); :meth:`WaitLog.done` logs once that the wait is over, if
anything was logged.
"""
from __future__ import annotations

import time
from typing import Callable, Hashable

WAIT_LOG_PERIOD_S = 5.0
"""How often a node repeats what it still waits for."""
UNKNOWN_NAME = "_NODE_NAME_UNKNOWN_"
"""What the graph reports for an endpoint whose node's name has not arrived yet (rmw)."""


def node_names(endpoints) -> list[str]:
    """The fully qualified node names of graph endpoints (``get_*_info_by_topic``), leaving out
    those whose name has not arrived yet."""
    return sorted(e.node_namespace.rstrip("/") + "/" + e.node_name for e in endpoints if e.node_name != UNKNOWN_NAME)


class WaitLog:
    """Rate-limited log lines about one wait (see the module docstring)."""

    def __init__(self, logger, grace_s: float = 0.0, period_s: float = WAIT_LOG_PERIOD_S):
        self.logger, self.grace_s, self.period_s = logger, grace_s, period_s
        self._since = None  # time.monotonic() when the wait began
        self._logged_at = None
        self._logged_state = None

    def waiting(self, state: Hashable, describe: Callable[[], str]) -> None:
        """Still waiting, with ``state`` (what there is so far, cheap to compare); ``describe()``
        makes the line, only when it is logged."""
        now = time.monotonic()
        if self._since is None:
            self._since = now
        if now - self._since < self.grace_s:
            return
        if self._logged_at is None or state != self._logged_state or now - self._logged_at >= self.period_s:
            self.logger.info(f"{describe()} ({now - self._since:.0f} s so far)")
            self._logged_at, self._logged_state = now, state

    def done(self, line: str) -> None:
        """The wait is over; ``line`` is logged (with how long it took) if the wait was."""
        if self._logged_at is not None:
            self.logger.info(f"{line} after {time.monotonic() - self._since:.1f} s of waiting")
        self._since = self._logged_at = self._logged_state = None


class SubscriberWait:
    """``wait_for_subscribers``: ready once each of ``publishers`` has ``want`` matched subscribers;
    until then :meth:`ready` logs, e.g., "waiting for 2 subscribers of /gr/rotor_state, have 1
    (/gr_monitor); start the missing ones or set wait_for_subscribers:=1". The subscribers' names
    come from the graph, asked at most every :data:`NAMES_PERIOD_S` (a node's name can arrive
    after its subscription: it is logged again once known)."""

    NAMES_PERIOD_S = 0.5

    def __init__(self, node, publishers, want: int):
        self.node, self.publishers, self.want = node, list(publishers), want
        self.log = WaitLog(node.get_logger())
        self._names, self._names_at = {}, None

    def ready(self) -> bool:
        counts = {pub.topic_name: pub.get_subscription_count() for pub in self.publishers}
        if all(count >= self.want for count in counts.values()):
            self.log.done(f"{self.want} subscriber{'s' if self.want != 1 else ''} of "
                          f"{', '.join(counts)}: starting")
            return True
        now = time.monotonic()
        if self._names_at is None or now - self._names_at >= self.NAMES_PERIOD_S:
            self._names = {topic: tuple(node_names(self.node.get_subscriptions_info_by_topic(topic)))
                           for topic in counts}
            self._names_at = now
        state = tuple((topic, count, self._names[topic]) for topic, count in counts.items())
        self.log.waiting(state, lambda: self.line(state))
        return False

    def line(self, state) -> str:
        def have(count, names):
            return f"{count} ({', '.join(names)})" if names else f"{count}"

        if len(state) == 1:
            ((topic, count, names),) = state
            what = f"of {topic}, have {have(count, names)}"
        else:
            what = (f"of each of {', '.join(topic for topic, _, _ in state)}: "
                    + ", ".join(f"{topic} has {have(count, names)}" for topic, count, names in state))
        return (f"waiting for {self.want} subscriber{'s' if self.want != 1 else ''} {what}; start the missing "
                f"ones or set wait_for_subscribers:={min(count for _, count, _ in state)}")
