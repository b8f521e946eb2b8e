"""The simulated cell: a robot and a laser that share one hidden truth.

The robot behaves as the RT system and servo of seed 7.1.1: each command
message moves the commanded position to ``reference + delta``; the encoder
follows with a first-order servo lag and reports whole counts; a delta that
changes by more than `BIT_JUMP_LIMIT` counts brakes the robot for good (the
encoder bit-jump error). The arm itself sits a little off what its encoders
say: each new command draws a joint deflection (about 2e-5 rad) and where
the shaft lies within its count, which the encoders cannot see. The laser
intersects the beam of the true kinematics with the true plates and reports
the distance with about 2 um of noise, or out of range outside the sensor's
range or off the plates' edges.

A new session (`start_session`) takes the robot's position as the new
reference, as a restarted application does on the real cell.

Fault injection for tests: `rt_silent`, `laser_silent`, `brake()`.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..hal.rt_protocol import BIT_JUMP_LIMIT
from ..model import beams_from_joints
from ..plane import distances_to_plane
from ..sensor import beam_from_phi
from .truth import make_truth

if TYPE_CHECKING:
    from ..profile import Profile
    from ..truth import CellTruth


class SimCell:
    """A simulated robot and laser.

    Parameters
    ----------
    profile : Profile
        The nominal cell, as the operator believes it.
    truth : CellTruth, optional
        The real cell; default `make_truth(profile, seed)`.
    seed : int or None
        Seeds the truth (when not given) and the noise.
    start_counts : array-like, shape (6,), optional
        Encoder counts at power-on; default home (the profile's zero).
    servo_lag_cycles : float
        Time constant of the servo, in command messages.
    joint_noise : float
        Standard deviation of the unseen joint deflection, rad.
    laser_noise_mm : float
        Standard deviation of a laser reading, mm.
    """

    def __init__(self, profile: Profile, truth: CellTruth | None = None, seed: int | None = None,
                 start_counts: ArrayLike | None = None, servo_lag_cycles: float = 3.0, joint_noise: float = 2e-5,
                 laser_noise_mm: float = 0.002) -> None:
        self.profile = profile
        self.truth = truth if truth is not None else make_truth(profile, seed)
        self.rng = np.random.default_rng(None if seed is None else seed + 1)
        # The laser's noise has a stream of its own: how many readings a stable
        # read takes depends on timing, and must not shift the poses' errors.
        self.laser_rng = np.random.default_rng(None if seed is None else [seed, 2])
        self.joint_noise = joint_noise
        self.laser_noise_mm = laser_noise_mm
        start = np.rint(profile.zero if start_counts is None else start_counts).astype(np.int64)
        self.reference = start.copy()
        self.position = start.astype(float)
        self.delta = np.zeros(6, dtype=np.int64)
        self._gain = 1.0 - np.exp(-1.0 / servo_lag_cycles)
        self._draw_pose_errors()
        self._target = self.reference + self.delta + self.within_count
        self.braked = False
        self.brake_reason: str | None = None
        self.rt_silent = False
        self.laser_silent = False
        self.messages = 0
        #: The last command messages received, (message number, delta), for tests.
        self.command_log: deque[tuple[int, NDArray[np.int64]]] = deque(maxlen=100_000)
        self._lock = threading.RLock()

    def _draw_pose_errors(self) -> None:
        self.deflection = self.rng.normal(0.0, self.joint_noise, 6)
        self.within_count = self.rng.uniform(-0.5, 0.5, 6)

    # --- robot -----------------------------------------------------------

    def command(self, delta: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
        """One RT command message: brake check, then one servo cycle.

        Parameters
        ----------
        delta : ndarray, shape (6,), int

        Returns
        -------
        (reference, current) : tuple of ndarray, shape (6,), int64, or None
            The answer; None while `rt_silent`.
        """
        delta = np.asarray(delta, dtype=np.int64)
        with self._lock:
            self.messages += 1
            self.command_log.append((self.messages, delta.copy()))
            if not self.braked and np.any(np.abs(delta - self.delta) > BIT_JUMP_LIMIT):
                jump = int(np.max(np.abs(delta - self.delta)))
                self.brake(f"encoder bit-jump error: delta changed by {jump} counts in one message")
            if not self.braked:
                if np.any(delta != self.delta):
                    self._draw_pose_errors()
                self.delta = delta.copy()
                self._target = self.reference + self.delta + self.within_count
                self.position += (self._target - self.position) * self._gain
            if self.rt_silent:
                return None
            return self.reference.copy(), self.current_counts()

    def start_session(self) -> None:
        """A new RT session, as the RT system starts one: the FD11 reference is where the robot is now, the delta 0.

        The robot stays where the last session left it (seed 7.1.1: the
        reference is the robot's encoder position when the application
        starts). A braked robot stays braked.
        """
        with self._lock:
            self.reference = self.current_counts()
            self.delta = np.zeros(6, dtype=np.int64)
            self._target = self.reference + self.delta + self.within_count

    def brake(self, reason: str = "brake applied") -> None:
        """Stop the robot where it is, as the controller's brakes do."""
        with self._lock:
            self.braked = True
            self.brake_reason = reason

    def current_counts(self) -> NDArray[np.int64]:
        """Encoder counts, shape (6,), int64."""
        return np.rint(self.position).astype(np.int64)

    def place(self, counts: ArrayLike) -> None:
        """Put the robot at rest at `counts` (for runs without the real-time loop).

        Parameters
        ----------
        counts : array-like, shape (6,), int
        """
        with self._lock:
            self._draw_pose_errors()
            self.delta = np.asarray(counts, dtype=np.int64) - self.reference
            self._target = self.reference + self.delta + self.within_count
            self.position = self._target.copy()

    def joints(self) -> NDArray[np.float64]:
        """The arm's true joint angles, shape (6,), rad."""
        with self._lock:
            return self.truth.joints(self.profile, self.position) + self.deflection

    # --- laser -----------------------------------------------------------

    def beam(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """True beam origin and direction in the world frame of the plates, shapes (3,), (3,)."""
        t = self.truth
        origins, directions = beams_from_joints(self.profile.dh, self.joints()[None, :], t.sensor_origin,
                                                beam_from_phi(t.sensor_phi), self.profile.base)
        return origins[0], directions[0]

    def distance_mm(self) -> float | None:
        """Noise-free distance to the nearest plate in range, mm, or None.

        A plate counts when the beam meets its front (the side its normal
        points to) ahead of the sensor and within its extent.
        """
        origin, direction = self.beam()
        plates = self.truth.plates
        beams = (np.broadcast_to(origin, (len(plates), 3)), np.broadcast_to(direction, (len(plates), 3)))
        best = None
        for plate, d in zip(plates, distances_to_plane(self.truth.n_tildes, *beams)):
            if np.dot(plate.normal, direction) >= 0 or not d > 0 or (best is not None and d >= best):
                continue
            if plate.contains(origin + d * direction)[0]:
                best = float(d)
        if best is None:
            return None
        lo, hi = self.profile.sensor_range
        return best * 1e3 if lo <= best <= hi else None

    def laser_reading(self) -> float | None:
        """One laser measurement, mm with noise, or None out of range."""
        with self._lock:
            d = self.distance_mm()
            return None if d is None else d + self.laser_rng.normal(0.0, self.laser_noise_mm)
