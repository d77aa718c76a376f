"""The example logs' script runs and remakes what examples/logs holds."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_make_example_logs_remakes_the_joint_log(tmp_path) -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "make_example_logs.py"), "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    names = {p.name for p in tmp_path.iterdir()}
    assert {"panda_trial_000.csv", "panda_trial_001.csv", "ra605_trial_000.csv", "panda_trial_000.mcap"} <= names
    # the RA605's CSV is written from the same simulation, digit for digit
    assert (tmp_path / "ra605_trial_000.csv").read_bytes() == (ROOT / "examples/logs/ra605_trial_000.csv").read_bytes()
