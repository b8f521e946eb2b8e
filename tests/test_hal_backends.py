"""Device backends: the simulated cell plugs into the hardware layer by configuration, as any other would."""

import subprocess
import sys
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points

import numpy as np
import pytest

from planecal_core.errors import InputError
from planecal_core.hal import DEVICE_GROUP, CellSpec, Devices, MotionLoop, factory, open_cell, parse_robot_spec
from planecal_core.sim import SimCell, SimLaser, SimRobot
from planecal_core.sim.backend import SimBackend


@dataclass(frozen=True)
class EchoSpec:
    scheme = "echo"

    def url(self):
        return "echo:"

    @property
    def name(self):
        return "echo robot"


class EchoBackend:
    """A backend the hardware layer has never heard of: a simulated cell under the scheme ``echo``."""

    scheme = "echo"
    forms = ("echo:",)
    title = "the echo cell"
    own_laser = True

    def parse(self, text):
        return EchoSpec()

    def open(self, profile, spec, period, reply_timeout):
        sim = SimCell(profile, seed=1)
        robot = SimRobot(sim)
        return Devices(robot, SimLaser(sim), MotionLoop(robot, period, reply_timeout), sim)


@pytest.fixture
def with_echo(monkeypatch):
    """`EchoBackend` installed in the entry-point group, beside the packaged ones."""
    installed = list(entry_points(group=DEVICE_GROUP))
    installed.append(EntryPoint("echo", f"{__name__}:EchoBackend", DEVICE_GROUP))

    def points(group, name=None):
        return [p for p in installed if p.group == group and (name is None or p.name == name)]

    monkeypatch.setattr(factory, "entry_points", points)
    monkeypatch.setattr(factory, "_installed", {})


def test_the_simulated_cell_is_an_installed_backend():
    (point,) = entry_points(group=DEVICE_GROUP, name="sim")
    assert point.load() is SimBackend
    assert isinstance(factory.device_backend("sim"), SimBackend)


def test_a_backend_from_the_entry_points_opens_a_cell(with_echo, mc70):
    assert "'echo:'" in str(pytest.raises(InputError, parse_robot_spec, "nope:").value)
    with open_cell(mc70, "echo:", period=0.002) as cell:
        assert isinstance(cell.sim, SimCell) and isinstance(cell.robot, SimRobot)
        cell.motion.follow([[50, 0, 0, 0, 0, 0], [100, 0, 0, 0, 0, 0]])
        assert cell.motion.wait_idle(2)
        assert np.array_equal(cell.sim.delta, [100, 0, 0, 0, 0, 0])
    with pytest.raises(InputError, match="the echo cell's robot and laser come together"):
        CellSpec.parse("echo:", "/dev/ttyUSB0")


def test_the_hardware_layer_loads_the_simulator_only_through_its_backend():
    code = ("import sys\n"
            "import planecal_core.hal as hal\n"
            "hal.CellSpec.parse('udp://10.0.0.2', '/dev/ttyUSB0')\n"
            "assert not [m for m in sys.modules if m.startswith('planecal_core.sim')], 'sim imported'\n"
            "hal.CellSpec.parse('sim:3')\n"
            "assert 'planecal_core.sim.backend' in sys.modules\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
