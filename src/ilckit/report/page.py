"""The report's one self-contained HTML file: plotly.js, style, script and data inlined.

Nothing is loaded from the network: plotly.js is the plotly package's own bundle, the
videos and images are data URIs, and the page opens from disk.
"""

from __future__ import annotations

import html

from ilckit.report.assets import APP_JS, CSS

NOT_RECORDED = "<p class='meta'>not recorded (runs before run.json was written)</p>"
NOT_SPECIFIED = "<p class='meta'>no run.toml (a run written before run specifications, or by a session alone)</p>"


def _short(value: object) -> str:
    """A setting for the eye: floats to 4 significant digits, lists of one repeated value once."""
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        items = [_short(v) for v in value]
        return items[0] + f" (all {len(items)})" if len(set(items)) == 1 and len(items) > 1 else ", ".join(items)
    return "none" if value is None else str(value)


def _table(items: dict[str, object]) -> str:
    cells = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_short(v))}</td></tr>" for k, v in items.items()
    )
    return f"<table>{cells}</table>"


def _conditions(conditions: dict[str, object] | None, trajectory: str = "") -> str:
    if not conditions:
        return "<p class='meta'>No convergence conditions for this law (IRLC's (18)-(20) apply to IRLC only).</p>"
    if "not_computed" in conditions:
        return f"<p class='meta'>Conditions not computed: {html.escape(str(conditions['not_computed']))}</p>"
    groups = ("translation", "rotation", "whole")
    head = "<tr><th></th>" + "".join(f"<th>{g}</th>" for g in groups) + "</tr>"

    def row(name: str, key: str) -> str:
        values = conditions.get(key, {})
        cells = "".join(f"<td>{_fmt(values.get(g))}</td>" for g in groups)  # type: ignore[union-attr]
        return f"<tr><th>{name}</th>{cells}</tr>"

    verdict = "hold" if conditions.get("satisfied") else "do not hold"
    return (
        f"<p>Conditions (18)-(20) {verdict} per DOF group at beta = {_fmt(conditions.get('beta'))}; largest admissible "
        f"beta (beta_max) {_fmt(conditions.get('beta_max'))}; evaluated along the {conditions.get('along')}"
        f"{' of ' + html.escape(trajectory) if trajectory else ''} (ilckit check irlc --scenario NAME evaluates the "
        "same trajectory; without it, the reference).</p>"
        f"<table>{head}{row('holds', 'holds')}{row('min g_edot (18)', 'g_edot_min')}{row('min g_e (19)', 'g_e_min')}"
        f"{row('min margin (20)', 'margin_20_min')}{row('beta_max', 'beta_max_per_group')}</table>"
        "<p class='meta'>The whole 6x6 test mixes [m] and [rad] and is for reference only.</p>"
    )


def _fmt(value: object) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return "n/a" if value is None else html.escape(str(value))


def _run_section(run: dict[str, object], k: int, videos: list[dict[str, str]]) -> str:
    count = len(run["rows"])  # type: ignore[arg-type]
    clips = "".join(
        f"<figure><video controls muted loop preload='metadata' width='320' height='240' src='{v['src']}'></video>"
        f"<figcaption>{html.escape(v['caption'])}</figcaption></figure>"
        for v in videos
    )
    settings = run.get("settings") or {}
    conditions = _conditions(run.get("conditions"), str(run.get("trajectory") or ""))  # type: ignore[arg-type]
    spec = _table(run["spec"]) if run.get("spec") else NOT_SPECIFIED  # type: ignore[arg-type]
    warnings = "".join(f"<li>{html.escape(w)}</li>" for w in run.get("warnings") or [])  # type: ignore[union-attr]
    return f"""
<section class="run" id="run-{k}">
<h2>{html.escape(str(run["name"]))}</h2>
<p class="meta">{html.escape(str(run["folder"]))}: {count} iterations of {run["duration"]:.3g} s, robot
{html.escape(str(run.get("robot")))}, law {html.escape(str(run.get("law") or "unknown"))}</p>
<div class="controls"><label for="iter-{k}">iteration</label>
<input type="range" id="iter-{k}" min="0" max="{count - 1}" value="0" step="1">
<span id="iter-label-{k}"></span><span id="badge-{k}" class="badge none"></span>
<span class="meta">drag, or click a point of the V or success plots; drag a box to zoom, double-click resets</span>
</div>
<div class="grid">
<div id="err-{k}" class="plot tall"></div><div id="pose-{k}" class="plot tall"></div>
<div id="vdv-{k}" class="plot"></div><div id="succ-{k}" class="plot"></div>
<div id="force-{k}" class="plot"></div><div id="corr-{k}" class="plot"></div>
</div>
{f'<div class="videos">{clips}</div>' if clips else ""}
<details open><summary>law settings</summary>{_table(settings) if settings else NOT_RECORDED}</details>
<details open><summary>convergence conditions</summary>{conditions}</details>
<details><summary>run specification (run.toml: ilckit learn --spec FOLDER reruns it)</summary>{spec}</details>
{f"<details><summary>warnings</summary><ul>{warnings}</ul></details>" if warnings else ""}
</section>"""


def render_page(
    title: str,
    subtitle: str,
    runs: list[dict[str, object]],
    videos: list[list[dict[str, str]]],
    notes: list[str],
    *,
    markdown_html: str = "",
    sweep: dict[str, object] | None = None,
    sweep_table: str = "",
) -> str:
    """The whole page."""
    from plotly.offline import get_plotlyjs

    from ilckit.io.outputs import strict_json

    data = strict_json({"runs": runs, "sweep": sweep}, separators=(",", ":"))  # NaN as null: JSON.parse takes no NaN
    data = data.replace("</", "<\\/")  # no "</script>" inside the script
    body = "".join(f"<p class='note'>{html.escape(n)}</p>" for n in notes)
    if markdown_html:
        body += f"<section class='markdown'>{markdown_html}</section>"
    if sweep is not None:
        body += (
            "<section><h2>heat map</h2><p class='meta'>click a cell to mark its settings in the table</p>"
            f"<div id='sweep-heatmap' class='plot tall'></div>{sweep_table}</section>"
        )
    body += "".join(_run_section(run, k, videos[k]) for k, run in enumerate(runs))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>{CSS}</style>
<script>{get_plotlyjs()}</script>
</head><body>
<header><h1>{html.escape(title)}</h1><p class="meta">{html.escape(subtitle)}</p></header>
{body}
<script>const DATA = {data};</script>
<script>{APP_JS}</script>
</body></html>
"""
