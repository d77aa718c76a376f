"""The report page's style and script (inlined into every report; plotly.js comes from the plotly package).

The script reads ``DATA`` (written by :mod:`ilckit.report.page`) and draws every figure
with plotly.js. Each run has one iteration control (a range input, also moved by a
click on the V or success plots); moving it redraws that run's time plots with the
iteration's signals and keeps the zoom (``uirevision``).
"""

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1500px;
       padding: 0 1.5em 3em; color: #1f2328; background: #fff; }
header { border-bottom: 1px solid #d0d7de; margin-bottom: 1em; }
h1 { font-size: 1.6em; margin: 0.6em 0 0.2em; } h2 { font-size: 1.3em; margin-top: 1.6em; }
.meta, .note { color: #57606a; font-size: 0.9em; }
.note { background: #fff8c5; border: 1px solid #d4a72c; padding: 0.4em 0.8em; border-radius: 6px; color: #3b2e00; }
.controls { position: sticky; top: 0; z-index: 5; background: #f6f8fa; border: 1px solid #d0d7de;
            border-radius: 6px; padding: 0.5em 1em; display: flex; gap: 1.5em; align-items: center; }
.controls input[type=range] { width: 28em; }
.badge { padding: 0.15em 0.6em; border-radius: 1em; font-size: 0.85em; font-weight: 600; }
.badge.ok { background: #dafbe1; color: #116329; } .badge.fail { background: #ffebe9; color: #82071e; }
.badge.none { background: #eaeef2; color: #57606a; }
.grid { display: grid; grid-template-columns: repeat(auto-fit, minmax(620px, 1fr)); gap: 0.6em; }
.plot { height: 380px; border: 1px solid #eaeef2; border-radius: 6px; }
.plot.tall { height: 480px; }
.videos { display: flex; gap: 1em; flex-wrap: wrap; margin: 0.8em 0; }
.videos figure { margin: 0; } .videos figcaption { font-size: 0.85em; color: #57606a; text-align: center; }
table { border-collapse: collapse; font-size: 0.88em; margin: 0.5em 0; }
th, td { border: 1px solid #d0d7de; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f6f8fa; } tr.hit td { background: #fff8c5; }
details { margin: 0.5em 0; } summary { cursor: pointer; font-weight: 600; }
.markdown img { max-width: 100%; }
"""

APP_JS = r"""
"use strict";
function f32(b64) {
  if (b64 === null || b64 === undefined) return null;
  const s = atob(b64); const u = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
  return new Float32Array(u.buffer);
}
const CONFIG = {responsive: true, displaylogo: false};
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"];
function base(title, extra) {
  return Object.assign({title: {text: title, font: {size: 14}}, margin: {l: 60, r: 60, t: 40, b: 75},
                        legend: {orientation: "h", y: -0.2, yanchor: "top"}, uirevision: "keep",
                        hovermode: "x unified"}, extra || {});
}
function rows(n, names) {
  const layout = {grid: {rows: n, columns: 1, pattern: "coupled"}};
  names.forEach((name, k) => { layout["yaxis" + (k ? k + 1 : "")] = {title: {text: name}}; });
  layout["xaxis"] = {title: {text: "time [s]"}};
  return layout;
}
function axisOf(k) { return k ? "y" + (k + 1) : "y"; }

function drawRun(run, index) {
  const t = f32(run.t);
  const cart = run.kind === "cartesian";
  const its = run.iterations.map((it) => ({
    error: it.error.map(f32), desired: it.desired.map(f32), measured: it.measured.map(f32),
    commanded: it.commanded ? it.commanded.map(f32) : null, force: it.force ? it.force.map(f32) : null,
    correction: it.correction.map(f32),
  }));
  const id = (name) => name + "-" + index;
  const n = run.labels.length;
  const slider = document.getElementById(id("iter"));
  const label = document.getElementById(id("iter-label"));
  const badge = document.getElementById(id("badge"));

  function timeTraces(i) {
    const it = its[i];
    const err = it.error.map((y, k) => ({x: t, y: y, name: run.labels[k] + " [" + run.units.error[k] + "]",
      line: {color: COLORS[k % 7], width: 1.2}, yaxis: cart ? axisOf(k < 3 ? 0 : 1) : "y"}));
    const poseRows = cart ? 3 : n;
    const pose = [];
    for (let k = 0; k < poseRows; k++) {
      pose.push({x: t, y: it.desired[k], name: "desired", legendgroup: "d", showlegend: k === 0,
                 line: {color: "#222", dash: "dash", width: 1.2}, yaxis: axisOf(k)});
      if (it.commanded) pose.push({x: t, y: it.commanded[k], name: "commanded", legendgroup: "c", showlegend: k === 0,
                 line: {color: "#ff7f0e", width: 1.2}, yaxis: axisOf(k)});
      pose.push({x: t, y: it.measured[k], name: "measured", legendgroup: "m", showlegend: k === 0,
                 line: {color: "#1f77b4", width: 1.4}, yaxis: axisOf(k)});
    }
    const force = it.force ? ["Fx", "Fy", "Fz", "|F|"].map((nm, k) => ({x: t, y: it.force[k], name: nm + " [N]",
      line: {color: k === 3 ? "#000" : COLORS[k], width: k === 3 ? 1.8 : 1}})) : [];
    const corrUnit = (k) => run.units.correction[k];
    const corr = it.correction.map((y, k) => ({x: t, y: y, name: run.labels[k] + " [" + corrUnit(k) + "]",
      line: {color: COLORS[k % 7], width: 1.2}, yaxis: cart ? axisOf(k < 3 ? 0 : 1) : "y"}));
    return {err, pose, force, corr};
  }
  const rowsY = cart ? ["position [mm]", "rotation [mrad]"] : null;
  const poseNames = cart ? ["x [mm]", "y [mm]", "z [mm]"] : run.labels.map((l) => l + " [mrad]");
  const layouts = {
    err: base(cart ? "pose error xi_R - xi per DOF" : "joint error q_des - q [mrad]",
              cart ? rows(2, rowsY) : {xaxis: {title: {text: "time [s]"}}}),
    pose: base(cart ? "TCP position: desired, commanded, measured" : "joints: desired, commanded, measured",
               rows(poseNames.length, poseNames)),
    force: base("external force at the TCP", {xaxis: {title: {text: "time [s]"}}, yaxis: {title: {text: "[N]"}}}),
    corr: base({pose: "correction the law applied: commanded - desired pose",
                wrench: "the learned wrench (eq. 13)",
                offset: "correction the law applied: command offset -r",
                feedforward: "correction the law applied: -u_ILC"}[run.correction_kind] || "correction",
               cart ? rows(2, rowsY) : {xaxis: {title: {text: "time [s]"}}}),
  };
  function drawTime(i) {
    const tr = timeTraces(i);
    Plotly.react(id("err"), tr.err, layouts.err, CONFIG);
    Plotly.react(id("pose"), tr.pose, layouts.pose, CONFIG);
    const forceDiv = document.getElementById(id("force"));
    if (tr.force.length) {
      if (forceDiv.dataset.empty) { forceDiv.innerHTML = ""; delete forceDiv.dataset.empty; }
      Plotly.react(forceDiv, tr.force, layouts.force, CONFIG);
    } else if (!forceDiv.dataset.empty) {
      Plotly.purge(forceDiv);
      forceDiv.dataset.empty = "1";
      forceDiv.innerHTML = "<p class='meta' style='padding:1em'>no external force in this iteration</p>";
    }
    Plotly.react(id("corr"), tr.corr, layouts.corr, CONFIG);
  }

  const iters = run.rows.map((r) => r.iteration);
  const hasV = run.rows.some((r) => r.V !== undefined && r.V !== null);
  function marker(i) {
    return [{type: "line", xref: "x", yref: "paper", x0: iters[i], x1: iters[i], y0: 0, y1: 1,
             line: {color: "#d62728", width: 2, dash: "dot"}}];
  }
  function drawIterationPlots(i) {
    let traces, layout;
    if (hasV) {
      traces = [{x: iters, y: run.rows.map((r) => r.V), name: "V (eq. 21)", mode: "lines+markers"},
                {x: iters, y: run.rows.map((r) => r.dV), name: "Delta V (eq. 26)", type: "bar", yaxis: "y2",
                 marker: {color: run.rows.map((r) => (r.dV !== null && r.dV > 0) ? "#d62728" : "#2ca02c")}}];
      layout = base("performance index V and Delta V", {hovermode: "closest", shapes: marker(i),
        xaxis: {title: {text: "iteration"}, dtick: 1}, yaxis: {title: {text: "V"}},
        yaxis2: {title: {text: "Delta V"}, overlaying: "y", side: "right", zeroline: true,
                 tickformat: ".2~g", automargin: true}});
    } else {
      traces = [{x: iters, y: run.rows.map((r) => r.error_norm * 1000), name: "RMS error norm", mode: "lines+markers"}];
      layout = base("error norm per iteration [mm or mrad]", {hovermode: "closest", shapes: marker(i),
        xaxis: {title: {text: "iteration"}, dtick: 1}, yaxis: {type: "log"}});
    }
    Plotly.react(id("vdv"), traces, layout, CONFIG);
    const hasSuccess = run.rows.some((r) => r.success !== undefined && r.success !== null);
    const force = run.rows.map((r) => r.peak_contact_force_N);
    const st = [];
    if (!hasSuccess && !force.some((f) => f)) {
      document.getElementById(id("succ")).innerHTML =
        "<p class='meta' style='padding:1em'>no success test and no contact in this run</p>";
      return;
    }
    if (force.some((f) => f)) st.push({x: iters, y: force, type: "bar", name: "peak contact force [N]",
                                        marker: {color: "#9ecae1"}});
    if (hasSuccess) st.push({x: iters, y: run.rows.map(() => 0), mode: "markers", name: "success",
      yaxis: "y2", marker: {size: 14, symbol: run.rows.map((r) => r.success ? "star" : "x"),
                             color: run.rows.map((r) => r.success ? "#2ca02c" : "#d62728")},
      text: run.rows.map((r) => r.success ? "success" : "no success"), hoverinfo: "x+text"});
    const reflexes = run.rows.filter((r) => r.reflex);  // where a real Franka's collision reflex would stop the trial
    if (reflexes.length) st.push({x: reflexes.map((r) => r.iteration), y: reflexes.map(() => 0.6), mode: "markers",
      name: "a real Franka's reflex would stop it", yaxis: "y2",
      marker: {size: 11, symbol: "octagon", color: "#ff7f0e"},
      text: reflexes.map((r) => "reflex at " + r.reflex), hoverinfo: "x+text"});
    Plotly.react(id("succ"), st, base(hasSuccess ? "success per iteration, peak contact force" : "peak contact force",
      {hovermode: "closest", shapes: marker(i), xaxis: {title: {text: "iteration"}, dtick: 1},
       yaxis: {title: {text: "[N]"}, rangemode: "tozero", autorange: true},
       yaxis2: {overlaying: "y", side: "right", visible: false, range: [-1, 1]}}),
      CONFIG);
  }
  function select(i) {
    slider.value = i;
    const r = run.rows[i];
    label.textContent = "iteration " + r.iteration + " of " + iters[iters.length - 1];
    if (r.success === true) { badge.textContent = "success"; badge.className = "badge ok"; }
    else if (r.success === false) { badge.textContent = "no success"; badge.className = "badge fail"; }
    else { badge.textContent = "no success test"; badge.className = "badge none"; }
    if (r.reflex) badge.textContent += (r.stopped ? "; the robot's reflex stopped it at "
                                                  : "; a real Franka's reflex would stop it at ") + r.reflex;
    drawTime(i);
    drawIterationPlots(i);
  }
  slider.addEventListener("input", () => select(Number(slider.value)));
  select(0);
  for (const name of ["vdv", "succ"]) {
    const div = document.getElementById(id(name));
    if (typeof div.on !== "function") continue;  // not a plot (no success test and no contact)
    div.on("plotly_click", (ev) => {
      const k = iters.indexOf(Math.round(ev.points[0].x));
      if (k >= 0) select(k);
    });
  }
}

function drawSweep(sweep) {
  const div = document.getElementById("sweep-heatmap");
  const trace = {type: "heatmap", x: sweep.x.map(String), y: sweep.y.map(String), z: sweep.z, text: sweep.text,
                 texttemplate: "%{text}", colorscale: "Viridis", reversescale: sweep.lower_is_better,
                 hovertemplate: sweep.x_name + " %{x}<br>" + sweep.y_name + " %{y}<br>%{text}<extra></extra>"};
  const blank = sweep.z.map((row) => row.map((v) => v === null ? 0 : null));
  const empty = {type: "heatmap", x: trace.x, y: trace.y, z: blank,
                 text: sweep.text, texttemplate: "%{text}", colorscale: [[0, "#d0d7de"], [1, "#d0d7de"]],
                 showscale: false, hovertemplate: trace.hovertemplate};  // cells without a value: grey, clickable
  Plotly.react(div, [trace, empty], base(sweep.title, {hovermode: "closest",
    xaxis: {title: {text: sweep.x_name}, type: "category"}, yaxis: {title: {text: sweep.y_name}, type: "category"}}),
    CONFIG);
  div.on("plotly_click", (ev) => {
    const p = ev.points[0];
    const key = p.pointIndex[1] + "|" + p.pointIndex[0];  // heat map points are indexed [row, column]
    document.querySelectorAll("#sweep-table tr.hit").forEach((tr) => tr.classList.remove("hit"));
    const hits = (sweep.cells[key] || []).map((k) => document.getElementById("row-" + k));
    hits.forEach((tr) => tr && tr.classList.add("hit"));
    if (hits.length && hits[0]) { location.hash = "row-" + sweep.cells[key][0]; }
  });
}

window.addEventListener("DOMContentLoaded", () => {
  if (DATA.sweep) drawSweep(DATA.sweep);
  (DATA.runs || []).forEach((run, k) => drawRun(run, k));
});
"""
