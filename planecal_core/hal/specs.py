"""Where the real devices are: specs that parse and format their configuration strings.

Robot, the RT system::

    udp://HOST[:PORT][?local_port=P]     PORT 5555, P 5556 by default

Laser, the Omron ZS controller::

    /dev/ttyUSB0 | COM3                  a serial port, 115200 8N1
    serial:///dev/pts/3?baud=115200      the same with options (baud, timeout_ms)
    loop:// | socket://HOST:PORT | ...   any other pyserial URL, with its own options

``Spec.parse(text)`` reads a string, ``spec.url()`` writes the one that
reads back to the same spec, and ``spec.name`` is how messages name the
device. Other robot schemes (the simulated cell's ``sim``) come from the
backends of `planecal_core.hal.factory`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar
from urllib.parse import parse_qs, quote, unquote, urlsplit

from ..errors import InputError
from .rt_protocol import PC_PORT, RT_PORT
from .transports import is_loopback_host

DEFAULT_BAUD = 115200
#: How long the laser driver waits for an answer, s.
LASER_TIMEOUT = 0.1
#: What a laser string must look like, for the messages that refuse one.
LASER_FORMS = "a serial device such as /dev/ttyUSB0, or serial:///dev/...?baud=B"


def int_option(text: str, what: str, spec: str, low: int = 0, high: int = 65535) -> int:
    """The integer `text` of option `what` in configuration string `spec`, within [low, high].

    Raises
    ------
    InputError
        Naming `spec`, `what` and the range.
    """
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        raise InputError(f"{spec!r}: {what}: expected an integer from {low} to {high}, got {text!r}")
    return value


def query_options(query: str, allowed: tuple[str, ...], spec: str) -> dict[str, str]:
    """The ``key=value`` options of a URL's query, each one of `allowed` (the last of a repeated key wins).

    Raises
    ------
    InputError
        An option not in `allowed`.
    """
    options = {k: v[-1] for k, v in parse_qs(query, keep_blank_values=True).items()}
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InputError(f"{spec!r}: unknown option {unknown[0]!r} (expected {', '.join(allowed)})")
    return options


@dataclass(frozen=True)
class UdpSpec:
    """The RT system: its address and the PC's port for its answers.

    Attributes
    ----------
    host : str
    port : int
        The RT system's port (5555).
    local_port : int
        The PC's port the answers come to (5556); 0 picks a free one.
    """

    host: str
    port: int = RT_PORT
    local_port: int = PC_PORT

    scheme: ClassVar[str] = "udp"
    #: The form of the string, for the messages that refuse one.
    forms: ClassVar[tuple[str, ...]] = ("udp://HOST:PORT?local_port=P",)

    @classmethod
    def parse(cls, text: str) -> UdpSpec:
        """The spec of ``udp://HOST[:PORT][?local_port=P]``.

        Raises
        ------
        InputError
            Naming the string and what is wrong with it.
        """
        return cls.from_address(text.strip())

    @classmethod
    def from_address(cls, address: str, port: int = RT_PORT, local_port: int = PC_PORT) -> UdpSpec:
        """The spec of ``HOST[:PORT]`` (or a whole ``udp://`` string), `port` and `local_port` where it has none.

        Raises
        ------
        InputError
        """
        text = address if address.startswith(f"{cls.scheme}://") else f"{cls.scheme}://{address}"
        parts = urlsplit(text)
        if not parts.hostname:
            raise InputError(f"robot {text!r}: no host")
        try:
            given_port = parts.port
        except ValueError:
            raise InputError(f"robot {text!r}: port: expected an integer from 1 to 65535") from None
        options = query_options(parts.query, ("local_port",), text)
        if "local_port" in options:
            local_port = int_option(options["local_port"], "local_port", text)
        return cls(parts.hostname, given_port or port, local_port)

    def url(self) -> str:
        """``udp://HOST:PORT?local_port=P``."""
        return f"{self.name}?local_port={self.local_port}"

    @property
    def name(self) -> str:
        """``udp://HOST:PORT``, as messages name the RT system."""
        return f"{self.scheme}://{self.host}:{self.port}"

    @property
    def loopback(self) -> bool:
        """The RT system is on this machine (an emulator)."""
        return is_loopback_host(self.host)


@dataclass(frozen=True)
class SerialSpec:
    """The laser controller's serial port.

    Attributes
    ----------
    device : str
        A device path (``/dev/ttyUSB0``, ``COM3``) or a pyserial URL
        (``loop://``, ``socket://HOST:PORT``), which carries its own options.
    baud : int
    timeout : float
        How long the driver waits for an answer, s.
    """

    device: str
    baud: int = DEFAULT_BAUD
    timeout: float = LASER_TIMEOUT

    scheme: ClassVar[str] = "serial"

    def __post_init__(self) -> None:
        if not self.device:
            raise InputError(f"laser: expected {LASER_FORMS}")
        if self.pyserial_url and (self.baud, self.timeout) != (DEFAULT_BAUD, LASER_TIMEOUT):
            # url() could not carry them: pyserial's URLs have options of their own.
            raise InputError(f"laser {self.device!r}: a pyserial URL takes no baud rate or timeout of ours")

    @classmethod
    def parse(cls, text: str, default_baud: int = DEFAULT_BAUD) -> SerialSpec:
        """The spec of a laser string (see the module), at `default_baud` where it names no baud rate.

        Raises
        ------
        InputError
            Naming the string and the option that is wrong.
        """
        text = text.strip()
        if not text.startswith(f"{cls.scheme}://"):
            return cls(text) if "://" in text else cls(text, default_baud)
        parts = urlsplit(text)
        options = query_options(parts.query, ("baud", "timeout_ms"), text)
        baud = int_option(options.get("baud", str(default_baud)), "baud", text, 50, 4_000_000)
        timeout_ms = int_option(options.get("timeout_ms", str(round(LASER_TIMEOUT * 1e3))), "timeout_ms", text, 1,
                                60_000)
        device = unquote(parts.netloc + parts.path)
        if not device:
            raise InputError(f"laser {text!r}: no device path")
        return cls(device, baud, timeout_ms / 1e3)

    def url(self) -> str:
        """``serial://DEVICE?baud=B`` (and ``&timeout_ms=T`` when not 100), or the pyserial URL itself."""
        if self.pyserial_url:
            return self.device
        timeout_ms = round(self.timeout * 1e3)
        extra = "" if timeout_ms == round(LASER_TIMEOUT * 1e3) else f"&timeout_ms={timeout_ms}"
        return f"{self.scheme}://{quote(self.device, safe='/:')}?baud={self.baud}{extra}"

    @property
    def name(self) -> str:
        """The device, as messages name the laser."""
        return self.device

    @property
    def pyserial_url(self) -> bool:
        """The device is a pyserial URL (``loop://``, ``socket://...``), not a port."""
        return "://" in self.device


__all__ = ["DEFAULT_BAUD", "LASER_FORMS", "LASER_TIMEOUT", "SerialSpec", "UdpSpec", "int_option", "query_options"]
