"""Device specs: each string parses to a spec that formats back to it; a cell's robot and laser go together."""

from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from planecal_core.errors import InputError
from planecal_core.hal import CellSpec, SerialSpec, UdpSpec, parse_robot_spec
from planecal_core.profile import ConnectionSection
from planecal_core.sim.backend import SimSpec

hosts = st.one_of(st.ip_addresses(v=4).map(str), st.from_regex(r"[a-z][a-z0-9-]{0,10}(\.[a-z]{2,5})?", fullmatch=True))
udp_specs = st.builds(UdpSpec, hosts, st.integers(1, 65535), st.integers(0, 65535))
devices = st.from_regex(r"(/dev/tty[A-Za-z]{1,4}[0-9]{0,2}|COM[1-9]|/tmp/a b%c&d)", fullmatch=True)
serial_specs = st.builds(
    SerialSpec, devices, st.integers(50, 4_000_000), st.integers(1, 60_000).map(lambda ms: ms / 1e3)
)
sim_specs = st.builds(SimSpec, st.none() | st.integers(0, 2**32 - 1))


@given(udp_specs)
def test_udp_spec_round_trips_through_its_url(spec):
    assert UdpSpec.parse(spec.url()) == spec
    assert parse_robot_spec(spec.url()) == spec
    assert spec.url().startswith(spec.name + "?")


@given(serial_specs)
def test_serial_spec_round_trips_through_its_url(spec):
    assert SerialSpec.parse(spec.url()) == spec


@given(sim_specs)
def test_sim_spec_round_trips_through_its_url(spec):
    assert parse_robot_spec(spec.url()) == spec


@given(udp_specs, serial_specs)
def test_cell_spec_of_the_real_cell_round_trips(robot, laser):
    assert CellSpec.parse(robot.url(), laser.url()) == CellSpec(robot, laser)


def test_pyserial_urls_keep_their_own_options():
    assert SerialSpec.parse("loop://", default_baud=9600) == SerialSpec("loop://")
    assert SerialSpec("socket://h:7").url() == "socket://h:7"
    with pytest.raises(InputError, match="pyserial URL"):
        SerialSpec("loop://", baud=9600)


def test_a_robot_and_a_laser_that_do_not_go_together_are_refused():
    assert CellSpec.parse("sim:4") == CellSpec.parse("sim:4", "sim") == CellSpec(SimSpec(4))
    with pytest.raises(InputError, match="simulated cell's robot and laser come together"):
        CellSpec.parse("sim", "/dev/ttyUSB0")
    with pytest.raises(InputError, match="come together"):
        CellSpec.parse("udp://10.0.0.2", "sim")
    with pytest.raises(InputError, match="laser: expected a serial device"):
        CellSpec.parse("udp://10.0.0.2")
    with pytest.raises(InputError, match="come together"):
        CellSpec(SimSpec(1), SerialSpec("/dev/ttyUSB0"))


def test_unknown_schemes_name_every_backend_form():
    with pytest.raises(InputError) as info:
        parse_robot_spec("tcp://x")
    assert str(info.value) == "robot 'tcp://x': expected 'udp://HOST:PORT?local_port=P', 'sim' or 'sim:SEED'"


def test_command_line_options_take_the_profile_connection_for_what_they_leave_out(mc70):
    connection = mc70.connection
    assert (connection.rt_port, connection.local_port, connection.laser_port, connection.laser_baud) == (
        5555, 5556, "/dev/ttyUSB0", 115200)
    assert CellSpec.from_options(ConnectionSection(), sim_seed=3) == CellSpec(SimSpec(3))
    assert CellSpec.from_options(ConnectionSection()) == CellSpec(SimSpec(None))
    lab = replace(ConnectionSection(), rt_port=6000, local_port=6001, laser_port="/dev/ttyS1", laser_baud=9600)
    assert CellSpec.from_options(rt="10.0.0.2", connection=lab) == CellSpec(
        UdpSpec("10.0.0.2", 6000, 6001), SerialSpec("/dev/ttyS1", 9600))
    given_all = CellSpec.from_options(lab, rt="10.0.0.2:7000", local_port=0, laser="/dev/ttyUSB3", baud=38400)
    assert given_all == CellSpec(UdpSpec("10.0.0.2", 7000, 0), SerialSpec("/dev/ttyUSB3", 38400))
    # A serial:// string that names its baud rate keeps it; one that does not takes the option's.
    assert (
        CellSpec.from_options(ConnectionSection(), rt="h", laser="serial:///dev/x?baud=1200", baud=38400).laser.baud
        == 1200
    )
    assert CellSpec.from_options(ConnectionSection(), rt="h", laser="serial:///dev/x", baud=38400).laser.baud == 38400
    assert CellSpec.from_options(ConnectionSection(), rt="udp://h:1?local_port=2", laser="/dev/x").robot == UdpSpec(
        "h", 1, 2
    )


@pytest.mark.parametrize("options, expected", [
    ({"laser": "/dev/x"}, "--laser: only with --rt"),
    ({"local_port": 1, "baud": 9600}, "--local-port, --baud: only with --rt"),
    ({"rt": "10.0.0.2"}, "--laser: which serial port"),
    ({"rt": "host:99999", "laser": "/dev/x"}, "port: expected an integer"),
    ({"rt": "", "laser": "/dev/x"}, "no host"),
])
def test_bad_command_line_options_are_named(options, expected):
    with pytest.raises(InputError, match=expected):
        CellSpec.from_options(ConnectionSection(), **options)
