"""Progress as people expect it, in real processes: tqdm's live bar on a terminal, one line per tenth of the work in a
log (no carriage returns), nothing with --quiet."""

from __future__ import annotations

import io
import os
import pty
import re
import subprocess
import sys
from pathlib import Path

from ilckit.progress import Progress

LEARN = ["-m", "ilckit.cli", "learn", "--robot", "panda", "--method", "irlc", "--iterations", "3", "--duration", "3",
         "--no-report"]  # fmt: skip


def test_lines_in_a_log_one_per_tenth() -> None:
    stream = io.StringIO()
    bar = Progress(40, "work", stream=stream)
    for k in range(41):
        bar.update(k)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert [int(re.match(r"work: (\d+)/40 ", line).group(1)) for line in lines] == [0, 4, 8, 12, 16, 20, 24, 28, 32,
                                                                                     36, 40]  # fmt: skip
    assert lines[5].startswith("work: 20/40 (50%), ") and "left" in lines[5] and "left" not in lines[-1]


def test_a_log_gets_lines_without_carriage_returns(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, *LEARN, "--out", str(tmp_path / "a")], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines and all(re.match(r"learn irlc.*: \d+/3 \(\d+%\), [\d.]+ s", line) for line in lines), lines
    assert "stopped:" in proc.stdout  # the results still print


def test_quiet_prints_only_results(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, *LEARN, "--quiet", "--out", str(tmp_path / "q")], capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0 and proc.stderr == ""
    assert "stopped:" in proc.stdout


def test_a_terminal_gets_a_live_bar_with_rate_and_time_left(tmp_path: Path) -> None:
    """stderr on a pseudo-terminal: tqdm redraws one line (carriage returns) with the rate and the time left."""
    leader, follower = pty.openpty()
    env = {**os.environ, "COLUMNS": "120"}
    proc = subprocess.Popen([sys.executable, *LEARN, "--out", str(tmp_path / "t")], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=follower, env=env)  # fmt: skip
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(leader)
    assert proc.wait(timeout=300) == 0
    text = b"".join(chunks).decode(errors="replace")
    assert "\r" in text and "learn irlc" in text
    assert re.search(r"\d+/3 \[[\d:]+<[\d:?]+, [\d.?]+ ?(s/it|it/s)\]", text), text


def test_the_report_command_prints_stage_lines_in_a_log_and_nothing_with_quiet(tmp_path: Path) -> None:
    run = tmp_path / "run"
    learn = subprocess.run([sys.executable, *LEARN, "--quiet", "--out", str(run)], capture_output=True, timeout=300)
    assert learn.returncode == 0
    report = [sys.executable, "-m", "ilckit.cli", "report", str(run), "--no-video", "--out"]
    logged = subprocess.run([*report, str(tmp_path / "a.html")], capture_output=True, text=True, timeout=300)
    assert logged.returncode == 0 and "\r" not in logged.stderr and "wrote" in logged.stdout
    lines = logged.stderr.strip().splitlines()
    # one line per stage: the run's data loaded, the videos (none), the page written
    assert [re.match(r"report run: (\d)/3 \(\d+%\), [\d.]+ s", line).group(1) for line in lines] == ["1", "2", "3"]
    quiet = subprocess.run([*report, str(tmp_path / "q.html"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert quiet.returncode == 0 and quiet.stderr == "" and "wrote" in quiet.stdout
