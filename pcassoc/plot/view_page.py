"""The fixed text of ``view.html``: its template (:data:`PAGE`, a :class:`string.Template`
with the fields ``title``, ``style``, ``plotly``, ``figure``, ``data`` and ``script``), its
style sheet (:data:`STYLE`) and its own script (:data:`SCRIPT`), which decodes the panel
data, draws the figure and fills the side panel on a click or from the address
(``#ps=ID``).  :func:`pcassoc.plot.html.view_html` fills the template in one pass."""

from __future__ import annotations

import string

__all__ = ["PAGE", "SCRIPT", "STYLE"]

#: Fixed element ids: plotly's are random by default, which would change the bytes.
_PLOT_ID = "pcassoc-plot"

STYLE = """
html, body { margin: 0; height: 100%; font-family: sans-serif; font-size: 13px; }
#pcassoc-view { display: flex; height: 100vh; }
#pcassoc-plot { flex: 1 1 auto; min-width: 0; height: 100%; }
#pcassoc-panel { flex: 0 0 360px; overflow-y: auto; padding: 8px 12px;
                 border-left: 1px solid #ccc; background: #fafafa; }
#pcassoc-panel h1 { font-size: 15px; margin: 4px 0 8px; word-break: break-all; }
#pcassoc-panel table { border-collapse: collapse; width: 100%; }
#pcassoc-panel td { padding: 2px 4px; vertical-align: top; border-bottom: 1px solid #eee; }
#pcassoc-panel td:first-child { color: #555; white-space: nowrap; }
#pcassoc-about { color: #444; margin-bottom: 8px; }
#pcassoc-series { height: 240px; }
"""

PAGE = string.Template("""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>${title}</title>
<style>${style}</style>
<script>window.PlotlyConfig = {MathJaxConfig: "local"};</script>
<script>${plotly}</script>
</head>
<body>
<div id="pcassoc-view">
<div id="pcassoc-plot"></div>
<aside id="pcassoc-panel">
<div id="pcassoc-about"></div>
<div id="pcassoc-selection"><p>Click a scatterer (its marker, link line or ellipsoid)
to see its link, score and displacement series.</p></div>
<div id="pcassoc-series"></div>
</aside>
</div>
<script type="application/json" id="pcassoc-figure">${figure}</script>
<script type="application/json" id="pcassoc-data">${data}</script>
<script>${script}</script>
</body>
</html>
""")

# The page's own script: decodes the panel data, draws the figure, and fills the panel
# on a click or from the address (#ps=ID).  Plain ES5-style JavaScript, no libraries
# beyond plotly.js; the panel is filled with textContent only (ids are never parsed as
# HTML).  The panel works without WebGL: only the 3-D plot needs it.
SCRIPT = r"""
(function () {
  "use strict";
  var TYPED = {f4: Float32Array, f8: Float64Array, i4: Int32Array, u2: Uint16Array,
               u1: Uint8Array};
  function decode(spec) {
    var raw = atob(spec.bdata), bytes = new Uint8Array(raw.length);
    for (var i = 0; i < raw.length; i++) { bytes[i] = raw.charCodeAt(i); }
    return new TYPED[spec.dtype](bytes.buffer);
  }
  var D = JSON.parse(document.getElementById("pcassoc-data").textContent);
  var FIG = JSON.parse(document.getElementById("pcassoc-figure").textContent);
  var ARRAYS = ["linked", "sigma_m", "facet_id", "object_id",
                "surface", "bhattacharyya", "margin", "link_rows", "ellipsoid_rows",
                "velocity_mm_per_yr", "series_slot", "series_mm"];
  ARRAYS.forEach(function (name) { if (D[name]) { D[name] = decode(D[name]); } });
  // the scatterers' and linked points' local coordinates are those the figure draws
  function xyz(trace) {
    var x = decode(trace.x), y = decode(trace.y), z = decode(trace.z);
    return function (i) { return [x[i], y[i], z[i]]; };
  }
  var psLocal = xyz(FIG.data[D.traces.ps]), linkVertex = xyz(FIG.data[D.traces.links]);
  var linkSlot = new Int32Array(D.ids.length).fill(-1);
  D.link_rows.forEach(function (r, k) { linkSlot[r] = k; });
  var rowOfId = {};
  D.ids.forEach(function (id, row) { rowOfId[id] = row; });
  var plot = document.getElementById("pcassoc-plot");
  var panel = document.getElementById("pcassoc-selection");

  function fmt(x, digits) {
    if (!isFinite(x)) { return "none"; }
    if (x !== 0 && Math.abs(x) < 0.01) { return x.toExponential(2); }
    return x.toFixed(digits);
  }
  function absolute(local) {
    return [0, 1, 2].map(function (a) { return fmt(D.origin_m[a] + local[a], 3); }).join(", ");
  }

  var about = document.getElementById("pcassoc-about");
  var o = D.origin_m;
  about.textContent = D.source + ": " + D.n_total + " scatterers (" + D.n_linked_total +
    " linked)" + (D.ids.length < D.n_total ? ", " + D.ids.length + " most ambiguous shown" : "") +
    "; " + D.ellipsoid_rows.length + " " + D.sigma + "-sigma ellipsoids (smallest margin first)." +
    " Axes are local: origin x0 = " + o[0].toFixed(0) + " m, y0 = " + o[1].toFixed(0) +
    " m, z0 = " + o[2].toFixed(0) + " m in " + D.crs + ".";
  about.setAttribute("data-origin", o.join(","));

  function row(table, label, value) {
    var tr = document.createElement("tr"), a = document.createElement("td"),
        b = document.createElement("td");
    a.textContent = label; b.textContent = value;
    tr.appendChild(a); tr.appendChild(b); table.appendChild(tr);
  }

  function series(r) {
    var target = document.getElementById("pcassoc-series");
    Plotly.purge(target);  // a chart of another scatterer: plotly's state and its DOM go
    target.textContent = "";
    if (!D.series_mm) { target.textContent = "No displacement series in this run."; return; }
    var slot = D.series_slot[r];
    if (slot < 0) {
      target.textContent = "Series left out of this page (size limit): see the run's tables.";
      return;
    }
    var T = D.series_dates.length, y = Array.prototype.slice.call(
      D.series_mm.subarray(slot * T, (slot + 1) * T));
    Plotly.newPlot(target, [{x: D.series_dates, y: y.map(function (v) {
      return isFinite(v) ? v : null; }), mode: "lines+markers", name: D.ids[r],
      marker: {size: 4}}],
      {margin: {l: 50, r: 10, t: 24, b: 36}, title: {text: "LOS displacement", font: {size: 12}},
       xaxis: {type: "date"}, yaxis: {title: {text: "mm"}}, showlegend: false},
      {displayModeBar: false, responsive: true});
  }

  function select(r, updateAddress) {
    var id = D.ids[r], linked = D.linked[r] === 1;
    panel.textContent = "";
    var h = document.createElement("h1");
    h.textContent = id;
    panel.appendChild(h);
    var table = document.createElement("table");
    row(table, "status", linked ? "linked" : "unlinked");
    var p = psLocal(r);
    row(table, "position (m)", absolute(p));
    row(table, "1-sigma x, y, z (m)", [0, 1, 2].map(function (a) {
      return fmt(D.sigma_m[3 * r + a], 3); }).join(", "));
    if (linked && linkSlot[r] >= 0) {
      var q = linkVertex(3 * linkSlot[r] + 1);
      row(table, "linked point (m)", absolute(q));
      var d = Math.sqrt([0, 1, 2].reduce(function (s, a) {
        return s + (q[a] - p[a]) * (q[a] - p[a]); }, 0));
      row(table, "distance (m)", fmt(d, 3));
      row(table, "facet", D.facet_id[r] >= 0 ? String(D.facet_id[r]) : "none");
      row(table, "object", D.object_id[r] >= 0 ? String(D.object_id[r]) : "none");
      row(table, "surface", D.surface_names[D.surface[r]] || "none");
    } else if (D.reason[r]) {
      row(table, "reason", D.reason[r]);
    }
    row(table, "B (Bhattacharyya)", fmt(D.bhattacharyya[r], 3));
    row(table, "margin (runner-up B - B)", fmt(D.margin[r], 3));
    if (D.velocity_mm_per_yr) { row(table, "velocity (mm/yr)", fmt(D.velocity_mm_per_yr[r], 2)); }
    panel.appendChild(table);
    panel.setAttribute("data-ps", id);
    series(r);
    if (updateAddress) {
      try { history.replaceState(null, "", "#ps=" + encodeURIComponent(id)); } catch (e) {}
    }
    if (plot.data) {
      Plotly.restyle(plot, {x: [[p[0]]], y: [[p[1]]], z: [[p[2]]]}, [D.traces.selected]);
    }
  }

  function fromAddress() {
    var m = /(?:^#|&)ps=([^&]*)/.exec(location.hash);
    if (!m) { return; }
    var id = decodeURIComponent(m[1]);
    if (Object.prototype.hasOwnProperty.call(rowOfId, id)) { select(rowOfId[id], false); }
    else { panel.textContent = "No scatterer " + id + " on this page."; }
  }

  function rowOfPoint(pt) {
    var c = pt.curveNumber, n = pt.pointNumber;
    if (c === D.traces.ps) { return n; }
    if (c === D.traces.links) { return D.link_rows[Math.floor(n / 3)]; }
    if (c === D.traces.ellipsoids) { return D.ellipsoid_rows[Math.floor(n / D.ellipsoid_vertices)]; }
    return -1;
  }

  var started = performance.now();
  fromAddress();
  window.addEventListener("hashchange", fromAddress);
  // the window may still be growing while the page loads (headless browsers do)
  window.addEventListener("load", function () { if (plot.data) { Plotly.Plots.resize(plot); } });
  try {
    Plotly.newPlot(plot, FIG.data, FIG.layout, FIG.config).then(function () {
      plot.setAttribute("data-render-ms", (performance.now() - started).toFixed(0));
      plot.on("plotly_click", function (event) {
        var r = event && event.points && event.points.length ? rowOfPoint(event.points[0]) : -1;
        // after the frame: plotly emits 3-D clicks from inside its render loop
        if (r >= 0) { setTimeout(function () { select(r, true); }, 0); }
      });
      fromAddress();
    }, function (err) { plot.setAttribute("data-error", String(err)); });
  } catch (err) {
    plot.setAttribute("data-error", String(err));
  }
})();
"""
