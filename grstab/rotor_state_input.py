"""Serialized RotorState messages into the monitor pipeline: what ``gr_monitor_node`` does with
the messages of one executor wake-up (its subscription is raw).

Messages of one layout (the same ``frame_id`` length and blade count: every message of one
publisher) are decoded together by :func:`grstab.bag.rotor_state_cdr.decode_rotor_states` and
staged with :meth:`MonitorPipeline.extend`; any other message is decoded on its own by the
caller's ``deserialize`` (rclpy's, in the node) and staged with :meth:`MonitorPipeline.append`,
which rejects it as ``wrong_length`` when its arrays do not fit the rotor. Bytes that do not
decode at all are counted as ``undecodable``. Order is kept: every message is staged in the order
it came.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .bag.rotor_state_cdr import decode_rotor_states
from .outputs import stamp_seconds
from .ingest import SampleBatch
from .pipeline import MonitorPipeline


@dataclass(frozen=True)
class StagedInput:
    """What :func:`stage_serialized` did: ``due`` True when :meth:`MonitorPipeline.process` is
    due; ``undecodable_error`` the error of the last message that did not decode ("" if none)."""

    due: bool
    undecodable_error: str = ""


def stage_serialized(pipeline: MonitorPipeline, serialized: list[bytes],
                     deserialize: Callable[[bytes], object]) -> StagedInput:
    """Stage ``serialized`` (CDR-encoded RotorState messages, in arrival order) in ``pipeline``.

    ``deserialize(data)`` decodes one message into an object with the RotorState fields; any
    exception it raises marks the message undecodable.
    """
    arrays, rows = decode_rotor_states(serialized, pipeline.rotor.n_blades)
    if arrays is not None:
        decoded = SampleBatch.from_measured(arrays.stamps_s, arrays.azimuth, arrays.omega, arrays.measured())
    due, error, bulk = False, "", []  # bulk: rows of ``decoded`` not yet staged, in order

    def stage_bulk() -> bool:
        if not bulk:
            return False
        batch = decoded.take(bulk)
        bulk.clear()
        return pipeline.extend(batch)

    for data, row in zip(serialized, rows.tolist()):
        if row >= 0:
            bulk.append(row)
            continue
        due |= stage_bulk()
        try:
            msg = deserialize(data)
        except Exception as exc:  # noqa: BLE001 - decoders raise many types for bytes that are not a message
            pipeline.reject_undecodable()
            error = f"{type(exc).__name__}: {exc}"
            continue
        due |= pipeline.append(stamp_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec), msg.azimuth, msg.omega,
                               msg.lag_angle, msg.lag_rate, msg.lag_acceleration, msg.hub_displacement,
                               msg.hub_velocity, msg.hub_acceleration)
    due |= stage_bulk()
    return StagedInput(due, error)
