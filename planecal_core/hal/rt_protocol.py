"""The RT system's UDP messages (seed appendix C, 7.1.1): bytes only.

PC to RT system (its port 5555), 48 bytes::

    delta_1 .. delta_6     int32 little-endian   encoder counts added to the reference
    -delta_1 .. -delta_6   int32 little-endian   the same, negated (a check)

RT system to PC (the PC's port 5556), 48 bytes, sent only in answer to a
message::

    reference_1 .. reference_6   uint32 little-endian   FD11 reference counts
    current_1 .. current_6       uint32 little-endian   current encoder counts

Commanded position = reference + delta. The RT system brakes the robot with
an encoder bit-jump error when a delta changes by more than
`BIT_JUMP_LIMIT` counts from one message to the next; planecal never lets it
change by more than `MAX_STEP`.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from typing import SupportsInt

import numpy as np
from numpy.typing import NDArray

from .faults import ProtocolError

N_AXES = 6
COMMAND_SIZE = 48
STATUS_SIZE = 48
RT_PORT = 5555
PC_PORT = 5556
#: Largest change of a delta between two messages that planecal sends (seed 7.1.2).
MAX_STEP = 50
#: Change above which the RT system brakes with an encoder bit-jump error.
BIT_JUMP_LIMIT = 60

_COMMAND = struct.Struct("<12i")
_STATUS = struct.Struct("<12I")
_INT32 = (-(2**31), 2**31 - 1)


def encode_command(deltas: Iterable[SupportsInt]) -> bytes:
    """The 48-byte message commanding `deltas`.

    Parameters
    ----------
    deltas : array-like, shape (6,), int
        Counts added to the reference.

    Returns
    -------
    bytes
    """
    values = [int(v) for v in deltas]
    if len(values) != N_AXES or any(not (_INT32[0] < v <= _INT32[1]) for v in values):
        raise ValueError(f"expected 6 deltas in the int32 range (negatable), got {values}")
    return _COMMAND.pack(*values, *(-v for v in values))


def decode_command(data: bytes) -> NDArray[np.int64]:
    """Deltas of a command message; the negated half must match.

    Parameters
    ----------
    data : bytes
        One command datagram, as the RT system receives it.

    Returns
    -------
    ndarray, shape (6,), int64
    """
    if len(data) != COMMAND_SIZE:
        raise ProtocolError(f"RT command: expected {COMMAND_SIZE} bytes, got {len(data)}")
    values = _COMMAND.unpack(data)
    deltas, negated = values[:N_AXES], values[N_AXES:]
    if any(d != -n for d, n in zip(deltas, negated)):
        raise ProtocolError(f"RT command: negated deltas {list(negated)} do not match deltas {list(deltas)}")
    return np.array(deltas, dtype=np.int64)


def encode_status(reference: Iterable[SupportsInt], current: Iterable[SupportsInt]) -> bytes:
    """The 48-byte answer of the RT system.

    Parameters
    ----------
    reference, current : array-like, shape (6,), int
        Encoder counts, 0 to 2**32 - 1.

    Returns
    -------
    bytes
    """
    values = [int(v) for v in reference] + [int(v) for v in current]
    if len(values) != 2 * N_AXES or any(not (0 <= v < 2**32) for v in values):
        raise ValueError(f"expected 6 + 6 counts in the uint32 range, got {values}")
    return _STATUS.pack(*values)


def decode_status(data: bytes) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Reference and current counts of an answer.

    Parameters
    ----------
    data : bytes
        One answer datagram, as the PC receives it.

    Returns
    -------
    reference : ndarray, shape (6,), int64
    current : ndarray, shape (6,), int64
    """
    if len(data) != STATUS_SIZE:
        raise ProtocolError(f"RT answer: expected {STATUS_SIZE} bytes, got {len(data)}")
    values = np.array(_STATUS.unpack(data), dtype=np.int64)
    return values[:N_AXES], values[N_AXES:]
