"""``ilckit report``: decimation against a reference, the page's data against the trials, self-containment, and the
page in a real browser (headless Chromium through Playwright: no console error, no network request, the iteration
control redraws the traces, the videos play)."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.report.data import decimate, decimate_time, pack
from ilckit.trial import Trial

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def unpack(text: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype="<f4")


def test_decimation_keeps_every_buckets_extremes_in_order() -> None:
    """Against a loop over the buckets: min and max of each, in the order they occur; a 1-sample spike survives."""
    rng = np.random.default_rng(4)
    y = rng.normal(size=6001)
    y[3001] = 40.0  # a contact spike one sample long
    out = decimate(y, buckets=600)
    size = -(-len(y) // 600)  # 11 samples per bucket, 546 buckets, the last one padded with its final value
    count = -(-len(y) // size)
    assert (size, count) == (11, 546)
    padded = np.concatenate([y, np.full(count * size - len(y), y[-1])])
    expected = []
    for k in range(count):
        seg = padded[k * size : (k + 1) * size]
        lo, hi = int(np.argmin(seg)), int(np.argmax(seg))
        expected += [seg[min(lo, hi)], seg[max(lo, hi)]]
    np.testing.assert_array_equal(out, expected)
    assert out.max() == 40.0 and len(out) == 2 * count
    t = np.arange(6001) * 1e-3
    x = decimate_time(t, 600)
    assert len(x) == 2 * count and np.all(np.diff(x) > 0) and x[0] == 0.0 and x[-1] <= t[-1]
    assert np.max(np.diff(x)) <= size * 1e-3 + 1e-12  # the time error is under one bucket
    np.testing.assert_array_equal(unpack(pack(np.array([1.5, -2.0, 3.25]))), [1.5, -2.0, 3.25])


@pytest.fixture(scope="module")
def learn_run(tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    """A 3-iteration IRLC run on the Panda (3 s point-to-point), its report written by ``learn``."""
    out = tmp_path_factory.mktemp("learn") / "run"
    argv = ["learn", "--robot", "panda", "--method", "irlc", "--iterations", "3", "--duration", "3", "--quiet",
            "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    return out


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("reproduce") / "res"
    argv = ["reproduce", "irlc-peg-in-hole", "--iterations", "2", "--seeds", "1", "--quiet", "--out", str(out)]
    assert cli.main(argv) == 0
    return out


def _data(page: str) -> dict:  # type: ignore[type-arg]
    match = re.search(r"<script>const DATA = (.*?);</script>", page, re.S)
    assert match is not None
    return json.loads(match.group(1).replace("<\\/", "</"))


def test_learn_writes_a_self_contained_report_of_its_trials(learn_run: Path) -> None:
    """The page's data are the trials' signals (decimated); nothing is fetched: no src/href to another file."""
    page = (learn_run / "report.html").read_text()
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=\"(?!data:)", page)
    assert "<video" in page and "data:video/webm;base64," in page
    data = _data(page)
    (run,) = data["runs"]
    assert [r["iteration"] for r in run["rows"]] == [0, 1, 2]
    assert run["settings"]["method"] == "irlc" and run["settings"]["beta"] == 0.5
    assert "beta_max" in run["conditions"] and run["conditions"]["along"].startswith("first trial")
    trial = Trial.load(learn_run / "trial_002.npz")
    from ilckit.geometry import pose_error_series

    error = pose_error_series(trial["ref_pose"], trial["pose"])
    np.testing.assert_allclose(unpack(run["iterations"][2]["error"][1]), decimate(1000 * error[:, 1]), rtol=1e-6)
    np.testing.assert_allclose(unpack(run["t"]), decimate_time(trial["t"]), rtol=1e-6)
    json.loads((learn_run / "run.json").read_text())  # the law's settings travel with the run
    assert (learn_run / "plant.xml").read_text().startswith("<mujoco")


def test_report_command_and_its_refusals(learn_run: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "r.html"
    assert cli.main(["report", str(learn_run), "--out", str(out), "--no-video", "--quiet"]) == 0
    assert "wrote" in capsys.readouterr().out and "<video" not in out.read_text()
    assert "videos not rendered (--no-video)" in out.read_text()
    assert cli.main(["report", str(tmp_path / "nothing")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert cli.main(["report", str(tmp_path)]) == 2
    assert "holds no learning run (summary.jsonl), reproduction (REPORT.md) or sweep" in capsys.readouterr().err
    assert cli.main(["report", str(learn_run), "--out", str(tmp_path / "r.txt")]) == 2
    assert "must end in .html" in capsys.readouterr().err


def test_without_an_opengl_context_the_report_says_so_in_one_line(learn_run: Path, tmp_path: Path, monkeypatch) -> None:
    """A backend that cannot make a context (osmesa is not installed here, or fails like one that is missing)."""
    from ilckit.report import write_report

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    page = write_report(learn_run, tmp_path / "r.html", progress=False).read_text()
    notes = re.findall(r"<p class='note'>([^<]*)</p>", page)
    assert len(notes) == 1 and notes[0].startswith("no OpenGL context for MuJoCo") and "videos are left out" in notes[0]
    assert "<video" not in page


def test_reproduction_report_has_the_papers_numbers_and_each_law(reproduction: Path) -> None:
    page = (reproduction / "report.html").read_text()
    data = _data(page)
    assert [r["name"] for r in data["runs"]] == ["irlc-peg-in-hole/paper_law", "irlc-peg-in-hole/recommended"]
    assert "(paper: 2)" in page  # REPORT.md's table: the paper's number next to ilckit's
    assert "data:image/png;base64," in page  # its figures inlined
    assert all(r["success"] is not None for run in data["runs"] for r in run["rows"])
    assert page.count("<video") >= 3  # iteration 0 (shared by both laws), first success or the last of each


def test_sweep_report_links_each_cell_to_its_settings(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    argv = ["sweep", "--scenario", "joint-tracking", "--grid", "q_cutoff=10,20", "--grid", "lead=0,1", "--duration",
            "1.5", "--iterations", "2", "--quiet", "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    assert cli.main(["report", str(out), "--quiet"]) == 0
    page = (out / "report.html").read_text()
    sweep = _data(page)["sweep"]
    assert sweep["x"] == [10.0, 20.0] and sweep["y"] == [0.0, 1.0]
    assert sorted(sweep["cells"]) == ["0|0", "0|1", "1|0", "1|1"]  # column|row of the heat map
    for rows in sweep["cells"].values():
        assert all(f"<tr id='row-{k}'>" in page for k in rows)


def test_report_size_is_bounded_by_decimation(reproduction: Path) -> None:
    """Each iteration costs 24 signals x 1092 float32 (about 140 kB of base64) for a 6 s trial at 1 kHz."""
    data = _data((reproduction / "report.html").read_text())
    for run in data["runs"]:
        for it in run["iterations"]:
            assert all(len(unpack(s)) == 1092 for s in it["error"] + it["desired"] + it["correction"])


def test_the_report_in_a_real_browser(reproduction: Path, tmp_path: Path) -> None:
    """From a file:// URL: no console error, no request but file: and data:, the iteration control changes the plotted
    error trace, every video has a playable source; a screenshot is kept for a person to look at."""
    from playwright.sync_api import sync_playwright

    assert CHROMIUM, "the browser test needs Debian's chromium: apt-get install chromium (.ci/run installs it)"

    errors: list[str] = []
    requests: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1400, "height": 1800})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: None if r.url.startswith(("file:", "data:")) else requests.append(r.url))
        page.goto((reproduction / "report.html").as_uri())
        page.wait_for_function("document.getElementById('err-0') && document.getElementById('err-0').data")
        before = page.evaluate("Array.from(document.getElementById('err-0').data[2].y)")
        page.eval_on_selector("#iter-0", "el => { el.value = el.max; el.dispatchEvent(new Event('input')); }")
        after = page.evaluate("Array.from(document.getElementById('err-0').data[2].y)")
        label = page.inner_text("#iter-label-0")
        page.wait_for_function(
            "Array.from(document.querySelectorAll('video')).every(v => v.readyState >= 2)", timeout=30000
        )
        videos = page.evaluate(
            "Array.from(document.querySelectorAll('video')).map(v => [v.readyState, v.duration, v.videoWidth,"
            " v.canPlayType('video/webm; codecs=\"vp9\"')])"
        )
        shot = Path(os.environ.get("ILCKIT_SCREENSHOT", tmp_path / "report.png"))
        page.screenshot(path=str(shot), full_page=False)
        browser.close()
    assert errors == [] and requests == []
    data = _data((reproduction / "report.html").read_text())
    last = data["runs"][0]["iterations"][-1]["error"][2]
    np.testing.assert_allclose(after, unpack(last), rtol=1e-6)  # z error of the last iteration
    assert not np.allclose(before, after)
    assert label == "iteration 1 of 1"
    assert videos and all(v[0] >= 2 and v[1] > 5.0 and v[2] == 320 and v[3] for v in videos)
    assert shot.stat().st_size > 50_000
