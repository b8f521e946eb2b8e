"""The repository's shipped files, by absolute path (from this file, never the working folder)."""

from __future__ import annotations

from pathlib import Path

#: The repository's root folder.
ROOT = Path(__file__).resolve().parents[2]
#: The shipped profiles (also installed as the package ``planecal_profiles``).
PROFILES = ROOT / "profiles"
MC70 = PROFILES / "nachi_mc70.toml"
MC70_3PLANES = PROFILES / "nachi_mc70_3planes.toml"
UR5 = PROFILES / "ur5.toml"
#: The shipped example data set and its hidden truth.
EXAMPLES = ROOT / "examples"
EXAMPLE_SAMPLES = EXAMPLES / "mc70_samples.txt"
EXAMPLE_TRUTH = EXAMPLES / "mc70_truth.json"
#: The touch-probe cell and its example touches with their hidden truth.
MC70_PROBE = PROFILES / "nachi_mc70_probe.toml"
EXAMPLE_PROBE_SAMPLES = EXAMPLES / "mc70_probe_samples.txt"
EXAMPLE_PROBE_TRUTH = EXAMPLES / "mc70_probe_truth.json"
