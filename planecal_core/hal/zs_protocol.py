"""The Omron ZS controller's serial measurement exchange (seed 7.1.3): bytes only.

The PC writes ``M\\r``; the controller answers 12 bytes, an ASCII signed
ten-digit integer and a carriage return, e.g. ``+0012520000\\r``. The
distance is ``value * 1e-6 + 80`` mm; a value that decodes to 0 mm
(``-0080000000``) means out of range. A lab whose firmware frames the
answer differently changes this module only.
"""

from __future__ import annotations

from .faults import ProtocolError

REQUEST = b"M\r"
TERMINATOR = b"\r"
REPLY_SIZE = 12
#: mm per unit of the reported integer, and the distance that 0 reports.
SCALE_MM = 1e-6
OFFSET_MM = 80.0
_OUT_OF_RANGE_VALUE = -round(OFFSET_MM / SCALE_MM)


def encode_request() -> bytes:
    """The measurement request, ``M\\r``."""
    return REQUEST


def encode_reading(distance_mm: float | None) -> bytes:
    """The 12-byte answer for a distance.

    Parameters
    ----------
    distance_mm : float or None
        None for out of range.

    Returns
    -------
    bytes
    """
    value = _OUT_OF_RANGE_VALUE if distance_mm is None else round((distance_mm - OFFSET_MM) / SCALE_MM)
    if abs(value) >= 10**10:
        raise ValueError(f"distance {distance_mm} mm does not fit ten digits")
    return f"{value:+011d}".encode("ascii") + TERMINATOR


def decode_reading(frame: bytes) -> float | None:
    """Distance of one answer.

    Parameters
    ----------
    frame : bytes
        12 bytes ending in ``\\r``.

    Returns
    -------
    float or None
        mm; None when the controller reports out of range.
    """
    text = frame.decode("ascii", errors="replace")
    if (len(frame) != REPLY_SIZE or not frame.endswith(TERMINATOR) or text[0] not in "+-"
            or not text[1:11].isdigit()):
        raise ProtocolError(f"laser: expected 12 bytes like '+0012520000\\r', got {frame!r}")
    value = int(text[:11])
    distance = value * SCALE_MM + OFFSET_MM
    return None if value == _OUT_OF_RANGE_VALUE else distance
