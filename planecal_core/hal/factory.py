"""Devices from configuration strings, as pyserial's URL handlers do.

Robot::

    sim | sim:SEED                       the simulated cell (one per seed)
    udp://HOST[:PORT][?local_port=P]     the RT system (PORT 5555, P 5556)

Laser::

    sim                                  the simulated cell's laser
    /dev/ttyUSB0 | COM3                  a serial port, 115200 8N1
    serial:///dev/pts/3?baud=115200      the same with options (baud, timeout_ms)
    loop:// | socket://HOST:PORT | ...   any other pyserial URL
"""

from __future__ import annotations

from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

from ..errors import InputError
from .rt_protocol import PC_PORT, RT_PORT

DEFAULT_BAUD = 115200
LASER_TIMEOUT = 0.1


@dataclass(frozen=True)
class SimSpec:
    seed: int | None = None


@dataclass(frozen=True)
class UdpSpec:
    host: str
    port: int = RT_PORT
    local_port: int = PC_PORT


@dataclass(frozen=True)
class SerialSpec:
    url: str
    baud: int = DEFAULT_BAUD
    timeout: float = LASER_TIMEOUT


def _int_option(text, what, spec, low=0, high=65535):
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        raise InputError(f"{spec!r}: {what}: expected an integer from {low} to {high}, got {text!r}")
    return value


def _sim(spec, device):
    if spec == "sim":
        return SimSpec()
    if spec.startswith("sim:"):
        return SimSpec(_int_option(spec[4:], f"{device} seed", spec, 0, 2**32 - 1))
    return None


def _options(query, allowed, spec):
    options = {k: v[-1] for k, v in parse_qs(query, keep_blank_values=True).items()}
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InputError(f"{spec!r}: unknown option {unknown[0]!r} (expected {', '.join(allowed)})")
    return options


def parse_robot_spec(spec):
    """`SimSpec` or `UdpSpec` of a robot configuration string."""
    spec = spec.strip()
    sim = _sim(spec, "robot")
    if sim is not None:
        return sim
    if not spec.startswith("udp://"):
        raise InputError(f"robot {spec!r}: expected 'sim', 'sim:SEED' or 'udp://HOST:PORT?local_port=P'")
    parts = urlsplit(spec)
    if not parts.hostname:
        raise InputError(f"robot {spec!r}: no host")
    try:
        port = parts.port or RT_PORT
    except ValueError:
        raise InputError(f"robot {spec!r}: port: expected an integer from 1 to 65535") from None
    options = _options(parts.query, ("local_port",), spec)
    local = _int_option(options["local_port"], "local_port", spec) if "local_port" in options else PC_PORT
    return UdpSpec(parts.hostname, port, local)


def parse_laser_spec(spec):
    """`SimSpec` or `SerialSpec` of a laser configuration string."""
    spec = spec.strip()
    sim = _sim(spec, "laser")
    if sim is not None:
        return sim
    if not spec:
        raise InputError("laser: expected 'sim', a serial device such as /dev/ttyUSB0, or serial:///dev/...?baud=B")
    if spec.startswith("serial://"):
        parts = urlsplit(spec)
        options = _options(parts.query, ("baud", "timeout_ms"), spec)
        baud = _int_option(options.get("baud", str(DEFAULT_BAUD)), "baud", spec, 50, 4_000_000)
        timeout = _int_option(options.get("timeout_ms", "100"), "timeout_ms", spec, 1, 60_000) / 1e3
        if not parts.path:
            raise InputError(f"laser {spec!r}: no device path")
        return SerialSpec(parts.path, baud, timeout)
    return SerialSpec(spec)


def open_robot(spec, sim_cell=None):
    """A robot driver for a configuration string (`SimRobot` needs `sim_cell`)."""
    from ..sim.devices import SimRobot
    from .drivers import RtRobot
    from .transports import UdpTransport

    parsed = parse_robot_spec(spec) if isinstance(spec, str) else spec
    if isinstance(parsed, SimSpec):
        return SimRobot(sim_cell)
    return RtRobot(UdpTransport(parsed.host, parsed.port, parsed.local_port))


def open_laser(spec, sim_cell=None):
    """A laser driver for a configuration string (`SimLaser` needs `sim_cell`)."""
    from ..sim.devices import SimLaser
    from .drivers import ZsLaser
    from .transports import SerialTransport

    parsed = parse_laser_spec(spec) if isinstance(spec, str) else spec
    if isinstance(parsed, SimSpec):
        return SimLaser(sim_cell)
    return ZsLaser(SerialTransport(parsed.url, parsed.baud, parsed.timeout))
