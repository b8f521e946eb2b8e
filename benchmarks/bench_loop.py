"""The 100 Hz motion loop against the emulator while the process does other work.

Runs `planecal emulate rt` in its own process and sends 3,000 cycles through
the real UDP driver with the loop that `open_cell` uses for the real RT
system (`ProcessMotionLoop`): first with this process idle (the baseline),
then while it keeps calibrating (numpy) and running pure-Python work. For
contrast, the same load against the in-process thread loop (`MotionLoop`).
Prints the period error (|interval between messages - 10 ms|) p50 and p99,
the lateness against the deadlines, and how many messages were sent more
than 2 ms late. Target: period error p99 under 2 ms under load.
"""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np

from planecal_core import calibrate, load_profile, load_samples
from planecal_core.hal import CYCLE, MotionLoop, RtRobot
from planecal_core.hal.factory import UdpSpec
from planecal_core.hal.motion_process import ProcessMotionLoop
from planecal_core.hal.transports import UdpTransport
from tests.support.paths import EXAMPLE_SAMPLES, MC70, ROOT

CYCLES = 3000
LATE = 0.002  # s after its deadline

#: The baseline, run beside each measurement: a bare sleep-until-deadline loop
#: with the motion process's scheduling, no sockets, no Python work. What it
#: misses, the machine (other processes, a starved virtual CPU) took.
BARE = """
import json, sys, time
import numpy as np
from planecal_core.hal.motion_process import raise_priority
raise_priority()
n, period = int(sys.argv[1]), float(sys.argv[2])
times, deadline = [], time.monotonic() + period
for _ in range(n):
    pause = deadline - time.monotonic()
    if pause > 0:
        time.sleep(pause)
    times.append(time.monotonic())
    deadline += period
    if time.monotonic() > deadline:
        deadline += (int((time.monotonic() - deadline) / period) + 1) * period
e = np.abs(np.diff(times) - period) * 1e3
print(json.dumps([float(np.percentile(e, 50)), float(np.percentile(e, 99))]))
"""


def busy(stop, profile, samples):
    """Calibrations and pure-Python loops, as a UI and a fit would do."""
    while not stop.is_set():
        calibrate(profile, samples)
        total = 0
        for i in range(200_000):
            total += i * i


def measure(port, load, in_process=False):
    import json

    bare = subprocess.Popen([sys.executable, "-c", BARE, str(CYCLES), str(CYCLE)], stdout=subprocess.PIPE,
                            text=True, cwd=ROOT)
    robot = RtRobot(UdpTransport("127.0.0.1", port, 0)) if in_process else None
    loop = MotionLoop(robot, period=CYCLE) if in_process else ProcessMotionLoop(UdpSpec("127.0.0.1", port, 0))
    stop = threading.Event()
    worker = None
    loop.start()
    if load:
        profile = load_profile(MC70)
        samples = load_samples(EXAMPLE_SAMPLES, profile)
        worker = threading.Thread(target=busy, args=(stop, profile, samples), daemon=True)
        worker.start()
    loop.follow(np.array([[k % 50, 0, 0, 0, 0, 0] for k in range(CYCLES)]))
    loop.wait_cycles(CYCLES + 10)
    stop.set()
    fault = loop.fault
    loop.close()
    if robot is not None:
        robot.close()
    if worker:
        worker.join()
    sent = list(loop.sent)[-CYCLES - 10:-10]
    times = np.array([t for t, _, _ in sent])
    deadlines = np.array([d for _, d, _ in sent])
    period_error = np.abs(np.diff(times) - CYCLE)
    bare_p50, bare_p99 = json.loads(bare.communicate()[0])
    lateness = times - deadlines
    return {
        "p50": np.percentile(period_error, 50) * 1e3,
        "p99": np.percentile(period_error, 99) * 1e3,
        "late_p99": np.percentile(lateness, 99) * 1e3,
        "late": int(np.sum(lateness > LATE)),
        "skipped": loop.late,
        "fault": fault,
        # A loop in a process of its own says how it is scheduled; the thread loop runs as the interpreter does.
        "priority": loop.priority or "normal (thread)",
        "bare_p50": bare_p50,
        "bare_p99": bare_p99,
    }


def main():
    emulator = subprocess.Popen([sys.executable, "-m", "planecal_core.cli", "emulate", "rt", "--profile",
                                 str(MC70), "--rt-port", "0"],
                                stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        port = int(emulator.stdout.readline().rsplit(":", 1)[1])
        idle = measure(port, load=False)
        loaded = measure(port, load=True)
        thread = measure(port, load=True, in_process=True)
    finally:
        emulator.terminate()
        emulator.wait(5)
    print(f"motion loop, {CYCLES} cycles of {CYCLE * 1e3:g} ms against `planecal emulate rt` (own process)")
    for name, r in (("process loop, idle", idle), ("process loop, loaded", loaded),
                    ("thread loop, loaded", thread)):
        print(f"  {name:20s}: period error p50 {r['p50']:.3f} ms, p99 {r['p99']:.3f} ms; "
              f"lateness p99 {r['late_p99']:.3f} ms; sent > {LATE * 1e3:g} ms late: {r['late']}; "
              f"deadlines skipped: {r['skipped']}; scheduling: {r['priority']}; fault: {r['fault']}")
        print(f"  {'':20s}  baseline beside it (bare sleep loop): period error p50 {r['bare_p50']:.3f} ms, "
              f"p99 {r['bare_p99']:.3f} ms; loop/baseline p99 ratio {r['p99'] / max(r['bare_p99'], 1e-6):.2f}")
    print(f"  loaded/idle period error p99 ratio: {loaded['p99'] / max(idle['p99'], 1e-6):.2f}")
    ok = loaded["p99"] < 2.0
    print(f"  target p99 < 2 ms under load: {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
