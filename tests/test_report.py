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
NO_GL = "no OpenGL context for MuJoCo"  # the page escapes what follows (MuJoCo&#x27;s)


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
    assert ("<video" in page and "data:video/webm;base64," in page) or NO_GL in page  # a clip, or the one line why not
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


def test_the_runs_digests_give_what_its_trials_give(learn_run: Path, tmp_path: Path) -> None:
    """The page data read from the digests the session wrote equal those computed from the trials; a digest that
    does not describe its trial as it is (rewritten trial, cut file, other version) is not used."""
    from ilckit.report.data import DIGESTS, load_run

    digests = sorted(p.name for p in (learn_run / DIGESTS).iterdir())
    assert digests == ["iteration_000.json", "iteration_001.json", "iteration_002.json"]
    run = tmp_path / "run"
    shutil.copytree(learn_run, run)  # sizes and modification times kept: the digests still describe the trials
    from_digests = load_run(run, "r")
    shutil.move(run / DIGESTS, tmp_path / "kept")
    from_trials = load_run(run, "r")
    assert from_digests == from_trials and len(from_trials["iterations"]) == 3
    shutil.move(tmp_path / "kept", run / DIGESTS)
    shutil.copy(run / "trial_000.npz", run / "trial_002.npz")  # iteration 2's trial replaced: its digest is stale
    (run / DIGESTS / "iteration_001.json").write_text('{"version": 1, "tr')  # cut
    record = json.loads((run / DIGESTS / "iteration_000.json").read_text())
    (run / DIGESTS / "iteration_000.json").write_text(json.dumps({**record, "version": 0, "signals": {}}))
    data = load_run(run, "r")
    assert data["iterations"][2] == {**from_trials["iterations"][0], "iteration": 2}  # trial 0's signals, read
    assert data["iterations"][:2] == from_trials["iterations"][:2]


def test_a_report_reads_no_trial_where_the_digests_serve(learn_run: Path, monkeypatch) -> None:
    import ilckit.report.data as data

    expected = data.load_run(learn_run, "r")

    def refuse(*_args, **_kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("a trial was read")

    monkeypatch.setattr(data.Trial, "load", refuse)
    assert data.load_run(learn_run, "r") == expected


@pytest.mark.parametrize("method", ["wrench", "ctrl-ilc", "cmd-ilc"])
def test_digests_of_every_correction_kind(method: str, joint_runs: Path, tmp_path: Path) -> None:
    """The learned wrench (IRLC eq. 13), u_ILC and the command offset: digests give what the trials give."""
    from ilckit.report.data import DIGESTS, load_run

    if method == "wrench":
        run = tmp_path / "wrench"
        argv = ["learn", "--robot", "panda", "--method", "irlc", "--form", "feedforward", "--iterations", "2",
                "--duration", "3", "--quiet", "--no-video", "--out", str(run)]  # fmt: skip
        assert cli.main(argv) == 0
        assert cli.main([*argv[:-1], str(tmp_path / "none"), "--no-report"]) == 0
        assert not (tmp_path / "none" / DIGESTS).exists()  # --no-report: nothing prepared for a report
    else:
        run = tmp_path / method
        shutil.copytree(joint_runs / method, run)
    from_digests = load_run(run, "r")
    shutil.rmtree(run / DIGESTS)
    from_trials = load_run(run, "r")
    kind = {"wrench": "wrench", "ctrl-ilc": "feedforward", "cmd-ilc": "offset"}[method]
    assert from_digests == from_trials and from_trials["correction_kind"] == kind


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
    """A backend that cannot make a context (osmesa is not installed here, or fails like one that is missing), for
    clips the report renders itself (a run filmed nothing: its clips folder removed)."""
    from ilckit.report import write_report

    run = tmp_path / "run"
    shutil.copytree(learn_run, run)
    shutil.rmtree(run / "clips", ignore_errors=True)
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    page = write_report(run, tmp_path / "r.html", progress=False).read_text()
    notes = re.findall(r"<p class='note'>([^<]*)</p>", page)
    assert len(notes) == 1 and notes[0].startswith(NO_GL) and "videos are left out" in notes[0]
    assert "<video" not in page


def test_reproduction_report_has_the_papers_numbers_and_each_law(reproduction: Path) -> None:
    page = (reproduction / "report.html").read_text()
    data = _data(page)
    assert [r["name"] for r in data["runs"]] == ["irlc-peg-in-hole/paper_law", "irlc-peg-in-hole/recommended"]
    assert "(paper: 2)" in page  # REPORT.md's table: the paper's number next to ilckit's
    assert "data:image/png;base64," in page  # its figures inlined
    assert all(r["success"] is not None for run in data["runs"] for r in run["rows"])
    if NO_GL not in page:  # iteration 0 (shared by both laws), first success or the last of each
        assert page.count("<video") >= 3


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


def test_the_report_of_a_16_iteration_6_s_peg_in_hole_run_stays_under_15_mb(tmp_path: Path) -> None:
    """The issue's case, as ``benchmarks/report.py`` runs it (which also times it): the recommended law on the
    peg-in-hole for 16 iterations, its clips filmed as it runs."""
    from ilckit.learning import IRLC
    from ilckit.learning.irlc import RECOMMENDED_SETTINGS
    from ilckit.papers.runs import DIVERGENCE_FACTOR
    from ilckit.report import write_report
    from ilckit.report.observers import report_observers
    from ilckit.scenarios import peg_in_hole
    from ilckit.session import Session, StopRules

    scenario = peg_in_hole(seed=0)
    law = IRLC(scenario.controller.stiffness, scenario.controller.damping, **RECOMMENDED_SETTINGS)  # type: ignore[attr-defined,arg-type]
    rules = StopRules(max_iterations=16, success=scenario.success, divergence_factor=DIVERGENCE_FACTOR)
    out = tmp_path / "run"
    Session(scenario.plant, scenario.controller, law, scenario.desired, rules=rules, out_dir=out, q0=scenario.q0,
            observers=report_observers(videos=True)).run()  # fmt: skip
    page = write_report(out, progress=False)
    data = _data(page.read_text())
    iterations = data["runs"][0]["iterations"]
    assert len(iterations) == 16 and data["runs"][0]["duration"] == pytest.approx(6.0, abs=0.01)
    assert page.stat().st_size < 15e6


def test_the_report_in_a_real_browser(reproduction: Path, tmp_path: Path) -> None:
    """From a file:// URL: no console error, no request but the page itself and data: URIs, the iteration control
    changes the plotted error trace, every video has a playable source and plays; a screenshot is kept for a person to
    look at."""
    rendered = NO_GL not in (reproduction / "report.html").read_text()
    shot = Path(os.environ.get("ILCKIT_SCREENSHOT", tmp_path / "report.png"))

    def script(page):  # type: ignore[no-untyped-def]
        page.wait_for_function("document.getElementById('err-0') && document.getElementById('err-0').data")
        before = page.evaluate("Array.from(document.getElementById('err-0').data[2].y)")
        page.eval_on_selector("#iter-0", "el => { el.value = el.max; el.dispatchEvent(new Event('input')); }")
        after = page.evaluate("Array.from(document.getElementById('err-0').data[2].y)")
        label = page.inner_text("#iter-label-0")
        if rendered:
            page.wait_for_function(
                "Array.from(document.querySelectorAll('video')).every(v => v.readyState >= 2)", timeout=30000
            )
        videos = page.evaluate(
            "Array.from(document.querySelectorAll('video')).map(v => [v.readyState, v.duration, v.videoWidth,"
            " v.canPlayType('video/webm; codecs=\"vp9\"')])"
        )
        played = []
        if rendered:  # each plays: its clock advances
            page.evaluate("Array.from(document.querySelectorAll('video')).forEach(v => { v.muted = true; v.play(); })")
            page.wait_for_function(
                "Array.from(document.querySelectorAll('video')).every(v => v.currentTime > 0.5)", timeout=30000
            )
            played = page.evaluate("Array.from(document.querySelectorAll('video')).map(v => v.currentTime)")
        page.screenshot(path=str(shot), full_page=False)
        return before, after, label, videos, played

    errors, requests, (before, after, label, videos, played) = _browse(reproduction / "report.html", script)
    assert errors == [] and requests == []
    html = (reproduction / "report.html").read_text()
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=\"(?!data:)|<source[^>]+src=\"(?!data:)", html)
    data = _data((reproduction / "report.html").read_text())
    last = data["runs"][0]["iterations"][-1]["error"][2]
    np.testing.assert_allclose(after, unpack(last), rtol=1e-6)  # z error of the last iteration
    assert not np.allclose(before, after)
    assert label == "iteration 1 of 1"
    if rendered:  # where rendering was possible, every video has a playable source
        assert videos and all(v[0] >= 2 and v[1] > 5.0 and v[2] == 320 and v[3] for v in videos)
        assert len(played) == len(videos) and all(t > 0.5 for t in played)
    else:
        assert videos == []
    assert shot.stat().st_size > 50_000


def _browse(path: Path, script) -> tuple[list[str], list[str], object]:  # type: ignore[no-untyped-def]
    """Open ``path`` in headless Chromium, run ``script(page)``; the console errors, requests for anything but the page
    itself and data: URIs (another file beside it included), and its result."""
    from playwright.sync_api import sync_playwright

    assert CHROMIUM, "the browser test needs Debian's chromium: apt-get install chromium (.ci/run installs it)"
    errors: list[str] = []
    requests: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1400, "height": 1800})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        own = path.as_uri()
        page.on("request", lambda r: None if r.url.startswith("data:") or r.url == own else requests.append(r.url))
        page.goto(path.as_uri())
        page.wait_for_load_state("load")
        result = script(page)
        browser.close()
    return errors, requests, result


@pytest.fixture(scope="module")
def joint_runs(tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    """Control- and command-based ILC on the RA605 (no success test, no contact, no V), reported together."""
    root = tmp_path_factory.mktemp("joint") / "res"
    for method in ("ctrl-ilc", "cmd-ilc"):
        argv = ["learn", "--robot", "ra605", "--method", method, "--iterations", "2", "--duration", "2", "--quiet",
                "--no-video", "--out", str(root / method)]  # fmt: skip
        assert cli.main(argv) == 0
    (root / "REPORT.md").write_text("# two joint laws\n")
    assert cli.main(["report", str(root), "--quiet"]) == 0
    return root


def test_joint_corrections_are_what_the_controller_applies(joint_runs: Path) -> None:
    """ctrl-ILC: -u_ILC [rad/s^2] (added to the acceleration with a minus); cmd-ILC: the robot tracks q_des - r, so
    the commanded trace is q_des - r and the correction -r [mrad]."""
    page = (joint_runs / "report.html").read_text()
    cmd, ctrl = _data(page)["runs"]  # sorted by folder name
    assert (ctrl["correction_kind"], cmd["correction_kind"]) == ("feedforward", "offset")
    assert ctrl["units"]["correction"] == ["rad/s^2"] * 6 and cmd["units"]["correction"] == ["mrad"] * 6
    trial = Trial.load(joint_runs / "ctrl-ilc" / "trial_001.npz")
    np.testing.assert_allclose(unpack(ctrl["iterations"][1]["correction"][2]), decimate(-trial["u_ilc"][:, 2]),
                               rtol=1e-6, atol=1e-6)  # fmt: skip
    trial = Trial.load(joint_runs / "cmd-ilc" / "trial_001.npz")
    assert np.any(trial["r"])
    np.testing.assert_allclose(unpack(cmd["iterations"][1]["commanded"][0]),
                               decimate(1000 * (trial["q_des"][:, 0] - trial["r"][:, 0])), rtol=1e-6)  # fmt: skip
    np.testing.assert_allclose(unpack(cmd["iterations"][1]["correction"][0]), decimate(-1000 * trial["r"][:, 0]),
                               rtol=1e-6, atol=1e-6)  # fmt: skip


def test_joint_runs_in_a_real_browser(joint_runs: Path) -> None:
    """A run without a success test, contact or V draws every plot of every run (the second one too), and its
    iteration control works."""

    def script(page):  # type: ignore[no-untyped-def]
        page.wait_for_function("document.getElementById('err-1') && document.getElementById('err-1').data")
        before = page.evaluate("Array.from(document.getElementById('corr-1').data[0].y)")
        page.eval_on_selector("#iter-1", "el => { el.value = 1; el.dispatchEvent(new Event('input')); }")
        after = page.evaluate("Array.from(document.getElementById('corr-1').data[0].y)")
        return before, after, page.inner_text("#succ-0"), page.evaluate("!!document.getElementById('vdv-1').data")

    errors, requests, (before, after, succ, vdv) = _browse(joint_runs / "report.html", script)
    assert errors == [] and requests == []
    assert not np.allclose(before, after) and "no success test and no contact" in succ and vdv


def test_sweep_cells_link_to_their_rows_in_a_real_browser(tmp_path: Path) -> None:
    """A click on any cell, one with a value or one without (grey), marks that cell's rows of the table."""
    out = tmp_path / "sweep"
    argv = ["sweep", "--scenario", "joint-tracking", "--grid", "q_cutoff=10,20", "--grid", "lead=0,1", "--duration",
            "1.5", "--iterations", "2", "--quiet", "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0 and cli.main(["report", str(out), "--quiet"]) == 0
    cells = _data((out / "report.html").read_text())["sweep"]["cells"]

    def script(page):  # type: ignore[no-untyped-def]
        page.wait_for_function("document.getElementById('sweep-heatmap').data")
        marked = {}
        for key in cells:
            ix, iy = (int(v) for v in key.split("|"))
            page.evaluate(
                "([ix, iy]) => { const d = document.getElementById('sweep-heatmap');"
                " d.emit('plotly_click', {points: [{pointIndex: [iy, ix]}]}); }",
                [ix, iy],
            )
            marked[key] = page.evaluate("Array.from(document.querySelectorAll('#sweep-table tr.hit')).map(r => r.id)")
        return marked

    errors, requests, marked = _browse(out / "report.html", script)
    assert errors == [] and requests == []
    assert marked == {key: [f"row-{k}" for k in rows] for key, rows in cells.items()}


def test_report_refuses_broken_records_in_one_line(learn_run: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import shutil as sh

    run = tmp_path / "run"
    sh.copytree(learn_run, run)
    (run / "run.json").write_text('{"law": "irl')  # cut by a kill
    assert cli.main(["report", str(run), "--no-video", "--quiet"]) == 0
    assert "is not valid JSON" in (run / "report.html").read_text()  # said in the run's warnings
    (run / "summary.jsonl").write_text('{"iterat')
    assert cli.main(["report", str(run), "--quiet"]) == 2
    assert "has no iteration in summary.jsonl" in capsys.readouterr().err
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text("{")
    assert cli.main(["report", str(sweep), "--quiet"]) == 2
    assert "is not a sweep's record" in capsys.readouterr().err
    blocked = tmp_path / "blocked"
    sh.copytree(learn_run, blocked)
    (blocked / "report.html").unlink()
    (blocked / "report.html").mkdir()  # the report cannot be written: refused, no .partial left behind
    assert cli.main(["report", str(blocked), "--no-video", "--quiet"]) == 2
    assert not (blocked / "report.html.partial").exists()
    assert not list(blocked.glob("*.partial")) and not list(blocked.glob(".*.partial"))
