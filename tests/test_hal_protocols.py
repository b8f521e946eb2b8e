"""The two protocols byte by byte, and the configuration strings (more in test_hal_specs)."""

import struct

import numpy as np
import pytest

from planecal_core.errors import InputError
from planecal_core.hal import ProtocolError, SerialSpec, UdpSpec, parse_robot_spec, rt_protocol, zs_protocol
from planecal_core.sim.backend import SimSpec


def test_rt_command_is_deltas_then_negated_deltas_little_endian():
    data = rt_protocol.encode_command([0x12345678, -1, 0, 50, -50, 7])
    assert len(data) == 48
    assert data[:4] == bytes([0x78, 0x56, 0x34, 0x12])
    assert data[4:8] == b"\xff\xff\xff\xff"
    assert struct.unpack("<12i", data) == (0x12345678, -1, 0, 50, -50, 7, -0x12345678, 1, 0, -50, 50, -7)
    assert rt_protocol.decode_command(data).tolist() == [0x12345678, -1, 0, 50, -50, 7]


def test_rt_command_with_bad_negation_or_size_is_refused():
    data = bytearray(rt_protocol.encode_command([1, 2, 3, 4, 5, 6]))
    data[24] ^= 1
    with pytest.raises(ProtocolError, match="negated"):
        rt_protocol.decode_command(bytes(data))
    with pytest.raises(ProtocolError, match="48 bytes"):
        rt_protocol.decode_command(bytes(47))


def test_rt_status_is_reference_then_current_uint32():
    ref = [8388608] * 6
    cur = [8388608, 8388908, 0, 2**32 - 1, 1, 2]
    data = rt_protocol.encode_status(ref, cur)
    assert data[:4] == (8388608).to_bytes(4, "little")
    assert data[36:40] == (2**32 - 1).to_bytes(4, "little")
    r, c = rt_protocol.decode_status(data)
    assert r.tolist() == ref and c.tolist() == cur


def test_zs_reading_of_the_seed_example():
    assert zs_protocol.encode_request() == b"M\r"
    assert zs_protocol.decode_reading(b"+0012520000\r") == pytest.approx(92.52)
    assert zs_protocol.decode_reading(b"-0010000000\r") == pytest.approx(70.0)
    assert zs_protocol.encode_reading(92.52) == b"+0012520000\r"
    assert zs_protocol.encode_reading(None) == b"-0080000000\r"
    assert zs_protocol.decode_reading(b"-0080000000\r") is None


@pytest.mark.parametrize("frame", [b"+001252000\r", b"0012520000\r\r", b"+00125200x0\r", b"+0012520000\n"])
def test_zs_malformed_answers_are_protocol_errors(frame):
    with pytest.raises(ProtocolError):
        zs_protocol.decode_reading(frame)


def test_configuration_strings():
    assert parse_robot_spec("sim") == SimSpec(None)
    assert parse_robot_spec("sim:42") == SimSpec(42)
    assert parse_robot_spec("udp://10.0.0.2:6000?local_port=7000") == UdpSpec("10.0.0.2", 6000, 7000)
    assert parse_robot_spec("udp://10.0.0.2") == UdpSpec("10.0.0.2", 5555, 5556)
    assert SerialSpec.parse("/dev/ttyUSB0") == SerialSpec("/dev/ttyUSB0", 115200)
    assert SerialSpec.parse("serial:///dev/pts/3?baud=9600") == SerialSpec("/dev/pts/3", 9600)
    for bad in ("tcp://x", "sim:x", "udp://h:1?foo=2", "udp://h:99999"):
        with pytest.raises(InputError):
            parse_robot_spec(bad)
    with pytest.raises(InputError, match="baud"):
        SerialSpec.parse("serial:///dev/pts/3?baud=fast")


def test_command_round_trip_batch_equals_loop():
    rng = np.random.default_rng(0)
    deltas = rng.integers(-(2**31) + 1, 2**31 - 1, size=(50, 6))
    for d in deltas:
        assert np.array_equal(rt_protocol.decode_command(rt_protocol.encode_command(d)), d)
