"""Benchmark: ``planecal calibrate`` of a 200 MB sample file (3.5 million rows).

Writes the file in a temporary folder (the example's 120 poses, each joint
moved by 0.01 rad, read under the example's truth with 2 um of laser noise),
then runs each measurement in a process of its own and reads its wall time
and peak resident memory (``os.wait4``'s rusage of that child):

* the same-run baselines: loading the file alone (``load_samples``, the
  streaming parse), and calibrating a tenth of its rows (time and memory
  should scale linearly);
* ``planecal calibrate FILE --profile nachi_mc70 --json``: exit 0, converged,
  every calibrated joint's zero reference within half a count of the truth.

Targets: the whole file under 60 s and under 1.5 GiB of peak memory (issue 9:
it took 4 min 45 s and 10.3 GiB). Exits 1 when one is missed or the result is
wrong. ``--rows N`` for a smaller file.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from planecal_core import load_profile, load_samples
from planecal_core.truth import load_truth
from tests.support.paths import EXAMPLE_SAMPLES, EXAMPLE_TRUTH, MC70, ROOT
from tests.support.synthetic import write_large_samples

ROWS = 3_500_000
TARGET_S = 60.0
TARGET_GIB = 1.5
#: A calibrated zero reference this far from the truth would be entered wrong (counts).
ZERO_TOLERANCE = 0.5

LOAD_ONLY = "import sys; from planecal_core import load_samples; print(len(load_samples(sys.argv[1])))"


def measure(argv: list[str], out: Path) -> tuple[float, float, int]:
    """Run `argv` with its stdout in `out`; its wall time (s), peak memory (GiB) and exit status."""
    with open(out, "wb") as f:
        start = time.perf_counter()
        child = subprocess.Popen(argv, stdout=f, cwd=ROOT)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_maxrss * 1024 / 2**30, child.returncode


def calibrate_argv(path: Path) -> list[str]:
    return [sys.executable, "-m", "planecal_core.cli", "calibrate", str(path), "--profile", str(MC70), "--json"]


def check_result(out: Path, truth_zero: np.ndarray) -> list[str]:
    """What is wrong with a calibration's JSON (nothing: [])."""
    result = json.loads(out.read_text())
    problems = [] if result["converged"] else [f"not converged: {result['reason']}"]
    zero = np.array(result["encoder_zero_counts"])
    for j in result["joints"]:
        error = zero[j - 1] - truth_zero[j - 1]
        if abs(error) > ZERO_TOLERANCE:
            problems.append(f"joint {j}: zero reference {error:+.3f} counts from the truth")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=ROWS, help=f"rows of the file (default {ROWS:,})")
    args = parser.parse_args()
    profile = load_profile(MC70)
    truth = load_truth(EXAMPLE_TRUTH)
    base = load_samples(EXAMPLE_SAMPLES, profile).counts
    with tempfile.TemporaryDirectory() as folder:
        big, tenth = Path(folder) / "big.txt", Path(folder) / "tenth.txt"
        start = time.perf_counter()
        size = write_large_samples(big, profile, truth, base, args.rows, np.random.default_rng(9))
        print(f"wrote {args.rows:,} rows ({size / 1e6:.0f} MB) in {time.perf_counter() - start:.1f} s")
        write_large_samples(tenth, profile, truth, base, args.rows // 10, np.random.default_rng(10))
        load_s, load_gib, load_status = measure([sys.executable, "-c", LOAD_ONLY, str(big)], Path(folder) / "load")
        tenth_s, tenth_gib, tenth_status = measure(calibrate_argv(tenth), Path(folder) / "tenth.json")
        out = Path(folder) / "big.json"
        cal_s, cal_gib, status = measure(calibrate_argv(big), out)
        problems = [f"exit status {status}"] if status else check_result(out, truth.encoder_zero)
        problems += [f"a baseline failed (exit {s})" for s in (load_status, tenth_status) if s]
    print(f"baseline, load only         : {load_s:6.1f} s  {load_gib:5.2f} GiB")
    print(f"baseline, {args.rows // 10:>9,} rows      : {tenth_s:6.1f} s  {tenth_gib:5.2f} GiB")
    print(f"calibrate {args.rows:>9,} rows      : {cal_s:6.1f} s  {cal_gib:5.2f} GiB   "
          f"(targets {TARGET_S:g} s, {TARGET_GIB:g} GiB)")
    if cal_s >= TARGET_S:
        problems.append(f"{cal_s:.1f} s, over the {TARGET_S:g} s target")
    if cal_gib >= TARGET_GIB:
        problems.append(f"{cal_gib:.2f} GiB, over the {TARGET_GIB:g} GiB target")
    for problem in problems:
        print(f"  MISSED: {problem}")
    print("targets met" if not problems else "TARGETS MISSED")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
