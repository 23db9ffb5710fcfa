"""Bulk CDR decoding (and encoding) of ``gr_stability_msgs/msg/RotorState`` with numpy.

Within one recording every RotorState message has the same layout: the same ``frame_id`` and the
same blade count give the same field offsets and the same size. :class:`RotorStateLayout` holds
those offsets (little-endian plain CDR, XCDR1, as ROS 2 and ``mcap_ros2`` write it: each primitive
aligned to its size relative to the payload after the 4-byte encapsulation header), so a block of
``m`` messages of that layout decodes as one ``(m, size)`` byte matrix and a few strided views,
instead of ``m`` calls of ``mcap_ros2``'s dynamic decoder (about 70 us each).

:func:`decode_rotor_states` takes a list of serialized messages, decodes the runs of messages that
share the first one's layout in bulk and reports which did not (row -1), for the caller to
decode those with the schema's dynamic decoder. ``tests/test_rotor_state_cdr.py`` checks every
message of the sample bags against ``mcap_ros2``'s decoder.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

ENCAPSULATION_LE = b"\x00\x01\x00\x00"
"""The CDR encapsulation header of little-endian plain CDR (the only one decoded in bulk)."""
HEADER_BYTES = len(ENCAPSULATION_LE)
SEQUENCES = ("lag_angle", "lag_rate", "lag_acceleration")
HUB_ARRAYS = ("hub_displacement", "hub_velocity", "hub_acceleration")


def _align(offset: int, size: int) -> int:
    return offset + (-offset) % size


@dataclass(frozen=True)
class RotorStateArrays:
    """``m`` RotorState messages as arrays: ``sec``, ``nanosec`` (m,) int64; ``azimuth`` (rad),
    ``omega`` (rad/s) (m,); ``lag_angle``, ``lag_rate``, ``lag_acceleration`` (m, N) in rad,
    rad/s, rad/s^2; ``hub_displacement``, ``hub_velocity``, ``hub_acceleration`` (m, 2) in m,
    m/s, m/s^2; ``frame_id`` (the same for all)."""

    sec: np.ndarray
    nanosec: np.ndarray
    azimuth: np.ndarray
    omega: np.ndarray
    lag_angle: np.ndarray
    lag_rate: np.ndarray
    lag_acceleration: np.ndarray
    hub_displacement: np.ndarray
    hub_velocity: np.ndarray
    hub_acceleration: np.ndarray
    frame_id: str = ""

    @property
    def stamps_s(self) -> np.ndarray:
        """Header stamps in s, shape (m,); -1 (an invalid stamp, which the monitor rejects as
        ``bad_stamp``) where ``nanosec`` is outside [0, 1e9), as :func:`grstab.outputs.stamp_seconds`."""
        valid = (self.nanosec >= 0) & (self.nanosec < 1_000_000_000)
        return np.where(valid, self.sec + 1e-9 * self.nanosec, -1.0)

    def measured(self) -> np.ndarray:
        """``[q, q', q'']`` with ``q = [hub x, y, lag 1..N]``, shape (m, 3 (N + 2)): the layout of
        :meth:`grstab.ingest.SampleBatch.from_measured`. An empty per-blade sequence is an absent
        channel (docs/sensors.md): NaN, as the pipeline stages it, never zeros."""
        n = max(self.lag_angle.shape[1], self.lag_rate.shape[1], self.lag_acceleration.shape[1])
        lag_angle, lag_rate, lag_acceleration = (
            values if values.shape[1] else np.full((values.shape[0], n), np.nan)
            for values in (self.lag_angle, self.lag_rate, self.lag_acceleration))
        return np.hstack([self.hub_displacement, lag_angle, self.hub_velocity, lag_rate,
                          self.hub_acceleration, lag_acceleration])


@dataclass(frozen=True)
class RotorStateLayout:
    """Byte offsets of one RotorState layout: ``frame_id`` of ``frame_bytes`` bytes (with its NUL)
    and ``n_blades`` per-blade values. Offsets are into the whole message (header included)."""

    frame_bytes: int
    n_blades: int

    @property
    def offsets(self) -> dict[str, int]:
        """Field name -> offset of its first value (sequence counts under ``<name>_count``)."""
        out = {"sec": 0, "nanosec": 4, "frame_length": 8}
        pos = _align(12 + self.frame_bytes, 8)
        out["azimuth"], out["omega"] = pos, pos + 8
        pos += 16
        for name in SEQUENCES:
            pos = _align(pos, 4)
            out[f"{name}_count"] = pos
            pos = _align(pos + 4, 8) if self.n_blades else pos + 4
            out[name] = pos
            pos += 8 * self.n_blades
        for name in HUB_ARRAYS:
            pos = _align(pos, 8)
            out[name] = pos
            pos += 16
        out["end"] = pos
        return {k: v + HEADER_BYTES for k, v in out.items()}

    @property
    def size(self) -> int:
        """Bytes of one message of this layout."""
        return self.offsets["end"]

    @classmethod
    def of(cls, data: bytes) -> "RotorStateLayout | None":
        """The layout of one serialized message; None when it is not little-endian CDR, too short, or its
        size, sequence counts or string terminator do not match a fixed layout."""
        if len(data) < HEADER_BYTES + 12 or data[:HEADER_BYTES] != ENCAPSULATION_LE:
            return None
        (frame_bytes,) = struct.unpack_from("<I", data, HEADER_BYTES + 8)
        if frame_bytes < 1 or HEADER_BYTES + 12 + frame_bytes + 20 > len(data):
            return None
        count_at = cls(frame_bytes, 0).offsets["lag_angle_count"]
        if count_at + 4 > len(data):  # a message cut short inside the alignment before the first count
            return None
        (n,) = struct.unpack_from("<I", data, count_at)
        layout = cls(frame_bytes, n)
        return layout if layout.matches(data) else None

    def matches(self, data: bytes) -> bool:
        """True when ``data`` is a message of exactly this layout (size, header, counts, string end)."""
        if len(data) != self.size or data[:HEADER_BYTES] != ENCAPSULATION_LE:
            return False
        o = self.offsets
        if struct.unpack_from("<I", data, o["frame_length"])[0] != self.frame_bytes:
            return False
        if data[o["frame_length"] + 4 + self.frame_bytes - 1] != 0:
            return False
        return all(struct.unpack_from("<I", data, o[f"{name}_count"])[0] == self.n_blades for name in SEQUENCES)

    def rows_match(self, block: np.ndarray) -> np.ndarray:
        """Which rows of ``block`` (m, size) uint8 are messages of this layout (the vectorised
        :meth:`matches`), shape (m,) bool."""
        o = self.offsets

        def u32(offset: int) -> np.ndarray:
            return block[:, offset:offset + 4].copy().view("<u4")[:, 0]

        good = np.all(block[:, :HEADER_BYTES] == np.frombuffer(ENCAPSULATION_LE, dtype=np.uint8), axis=1)
        good &= u32(o["frame_length"]) == self.frame_bytes
        good &= block[:, o["frame_length"] + 4 + self.frame_bytes - 1] == 0
        for name in SEQUENCES:
            good &= u32(o[f"{name}_count"]) == self.n_blades
        return good

    def decode(self, block: np.ndarray) -> RotorStateArrays:
        """Decode ``block``, shape (m, size) uint8 (each row one message of this layout)."""
        o, m, n = self.offsets, block.shape[0], self.n_blades

        def floats(name: str, count: int) -> np.ndarray:
            return block[:, o[name]:o[name] + 8 * count].copy().view("<f8").reshape(m, count).astype(float)

        def ints(name: str, dtype: str) -> np.ndarray:
            return block[:, o[name]:o[name] + 4].copy().view(dtype).reshape(m).astype(np.int64)

        frame = bytes(block[0, o["frame_length"] + 4:o["frame_length"] + 3 + self.frame_bytes]) if m else b""
        return RotorStateArrays(
            sec=ints("sec", "<i4"), nanosec=ints("nanosec", "<u4"),
            azimuth=floats("azimuth", 1)[:, 0], omega=floats("omega", 1)[:, 0],
            **{name: floats(name, n) for name in SEQUENCES}, **{name: floats(name, 2) for name in HUB_ARRAYS},
            frame_id=frame.decode("utf-8", errors="replace"))

    def encode(self, arrays: RotorStateArrays) -> list[bytes]:
        """Serialize ``arrays`` (its ``frame_id`` must have ``frame_bytes - 1`` UTF-8 bytes and its
        per-blade arrays ``n_blades`` columns); one ``bytes`` per message."""
        frame = arrays.frame_id.encode("utf-8")
        if len(frame) + 1 != self.frame_bytes or arrays.lag_angle.shape[1] != self.n_blades:
            raise ValueError("encode: the arrays do not have this layout's frame_id length and blade count")
        o, m = self.offsets, arrays.sec.shape[0]
        block = np.zeros((m, self.size), dtype=np.uint8)
        block[:, :HEADER_BYTES] = np.frombuffer(ENCAPSULATION_LE, dtype=np.uint8)

        def put(name: str, values, dtype: str) -> None:
            raw = np.ascontiguousarray(np.asarray(values, dtype=dtype).reshape(m, -1)).view(np.uint8)
            block[:, o[name]:o[name] + raw.shape[1]] = raw

        put("sec", arrays.sec, "<i4")
        put("nanosec", arrays.nanosec, "<u4")
        put("frame_length", np.full(m, self.frame_bytes), "<u4")
        start = o["frame_length"] + 4
        block[:, start:start + len(frame)] = np.frombuffer(frame, dtype=np.uint8)
        put("azimuth", arrays.azimuth, "<f8")
        put("omega", arrays.omega, "<f8")
        for name in SEQUENCES:
            put(f"{name}_count", np.full(m, self.n_blades), "<u4")
            put(name, getattr(arrays, name), "<f8")
        for name in HUB_ARRAYS:
            put(name, getattr(arrays, name), "<f8")
        return [row.tobytes() for row in block]


def decode_rotor_states(datas: list[bytes], n_blades: int | None = None) -> tuple[RotorStateArrays | None, np.ndarray]:
    """Decode the messages of ``datas`` that have the layout of the first decodable one (with
    ``n_blades`` per-blade values when given: a stray message of another blade count does not decide
    the layout for the others).

    Returns ``(arrays, index)``: ``arrays`` holds the decoded messages in order (None when no
    message has a fixed layout) and ``index`` (len(datas),) int gives each message's row in
    ``arrays``, or -1 for a message of another layout (to be decoded one by one).
    """
    index = np.full(len(datas), -1, dtype=np.int64)
    layout = next((lay for lay in map(RotorStateLayout.of, datas)
                   if lay is not None and (n_blades is None or lay.n_blades == n_blades)), None)
    if layout is None:
        return None, index
    size = layout.size
    sized = np.flatnonzero(np.fromiter(map(len, datas), dtype=np.int64, count=len(datas)) == size)
    if not sized.size:
        return None, index
    block = np.frombuffer(b"".join(datas[i] for i in sized), dtype=np.uint8).reshape(sized.size, size)
    good = layout.rows_match(block)
    index[sized[good]] = np.arange(int(good.sum()))
    return layout.decode(block[good]), index
