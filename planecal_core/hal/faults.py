"""What can go wrong with the cell's devices, as the operator reads it."""

from __future__ import annotations

from ..errors import DeviceError


class ProtocolError(DeviceError):
    """Bytes from a device that do not follow its protocol."""


class RobotSilent(DeviceError):
    """The RT system did not answer within the reply timeout."""


class RobotBraked(DeviceError):
    """The robot stopped following the commanded position (encoder bit-jump brake)."""


class LaserSilent(DeviceError):
    """The laser controller did not answer a measurement request."""


class ConnectionLost(DeviceError):
    """A device's port failed once open: the device is gone (a pty closed, a cable pulled)."""


class CellClosed(DeviceError):
    """The cell was closed while something still used it."""
