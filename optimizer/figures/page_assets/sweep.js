// The sweep page's feasibility map (optimizer/page.py, write_sweep_page): the margin of each cell
// over tension (and the first swept field); hovering a cell shows its margin, binding
// constraint and status.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("sweep-data").textContent);
  var C = window.McsynthCharts, el = C.el, fmt = C.fmt, finite = C.finite, extent = C.extent;
  var svg = document.getElementById("map");
  var T = data.tension, P = data.values || [0], field = data.field;
  var unitT = data.units.tension, unitF = field ? data.units[field] : "";
  var label = function (k) { return k >= 0 ? data.labels[k] : "-"; };

  function cellHtml(r, c) {
    var m = data.margin[r][c];
    var rows = ["tension = " + T[c] + " " + unitT];
    if (field) rows.push(field + " = " + P[r] + (unitF ? " " + unitF : ""));
    rows.push((data.feasible[r][c] ? "feasible" : "infeasible") + ", margin " + (finite(m) ? fmt(m, 2) + " N" : "-"));
    rows.push("binding " + label(data.binding[r][c]) + ", status " + label(data.status[r][c]));
    return rows.join("<br>");
  }
  function half(values) {  // half a cell along an axis
    var d = Infinity;
    for (var i = 1; i < values.length; i++) d = Math.min(d, values[i] - values[i - 1]);
    return isFinite(d) ? d / 2 : Math.max(Math.abs(values[0]) * 0.01, 0.5);
  }
  function nearest(values, v) {
    var best = 0;
    for (var i = 1; i < values.length; i++) if (Math.abs(values[i] - v) < Math.abs(values[best] - v)) best = i;
    return best;
  }
  var hT = half(T);
  var xLabel = (data.units.tension === "-" ? "tension scale [-]" : "tension f_t [N]");

  if (!field) {  // one axis: the margin against tension, a dot a cell
    var margins = data.margin[0];
    var chart = new C.Chart(svg, { width: 1000, height: 360, x: [T[0] - hT, T[T.length - 1] + hT], y: extent([margins, [0]]),
                                   padX: false, xLabel: xLabel, yLabel: "margin [N]", title: "smallest margin of each cell" });
    chart.hline(0, { stroke: "#888", "stroke-dasharray": "4 3" });
    chart.line(T, margins, { stroke: "#555", "stroke-width": 1 });
    T.forEach(function (t, c) {
      if (!finite(margins[c])) return;
      el("circle", { cx: chart.sx(t), cy: chart.sy(margins[c]), r: 3.5, "class": "cell",
                     fill: data.feasible[0][c] ? "#2ca02c" : "#d62728" }, chart.plot);
    });
    svg.addEventListener("mousemove", function (evt) {
      var p = C.local(svg, evt);
      if (p[0] < chart.left || p[0] > chart.right) { C.hideTip(); return; }
      C.showTip(evt, cellHtml(0, nearest(T, chart.ix(p[0]))));
    });
    svg.addEventListener("mouseleave", C.hideTip);
    return;
  }

  // two axes: a heat map, one pixel a cell, stretched over the plot
  var hP = half(P);
  var chart2 = new C.Chart(svg, { width: 1000, height: 520, x: [T[0] - hT, T[T.length - 1] + hT],
                                  y: [P[0] - hP, P[P.length - 1] + hP], padX: false, padY: false, xLabel: xLabel,
                                  yLabel: field + (unitF ? " [" + unitF + "]" : ""),
                                  title: "margin of each cell (green feasible, darker with more margin; red infeasible; grey not evaluated)" });
  var top = 0, bottom = 0;
  data.margin.forEach(function (row) { row.forEach(function (m) { if (finite(m)) { top = Math.max(top, m); bottom = Math.min(bottom, m); } }); });
  var canvas = document.getElementById("map-cells");
  canvas.width = T.length; canvas.height = P.length;
  var ctx = canvas.getContext("2d"), image = ctx.createImageData(T.length, P.length);
  for (var r = 0; r < P.length; r++) {
    for (var c = 0; c < T.length; c++) {
      var m = data.margin[r][c], o = 4 * ((P.length - 1 - r) * T.length + c), rgb;
      if (!finite(m)) rgb = [200, 200, 200];
      else if (data.feasible[r][c]) { var u = top > 0 ? Math.min(m / top, 1) : 1; rgb = [220 - 180 * u, 240 - 110 * u, 220 - 180 * u]; }
      else { var w = bottom < 0 ? Math.min(m / bottom, 1) : 1; rgb = [245 - 60 * w, 200 - 170 * w, 200 - 170 * w]; }
      image.data[o] = rgb[0]; image.data[o + 1] = rgb[1]; image.data[o + 2] = rgb[2]; image.data[o + 3] = 255;
    }
  }
  ctx.putImageData(image, 0, 0);
  el("image", { href: canvas.toDataURL(), x: chart2.left, y: chart2.top, width: chart2.right - chart2.left,
                height: chart2.bottom - chart2.top, preserveAspectRatio: "none", style: "image-rendering: pixelated" },
     chart2.plot);
  canvas.style.display = "none";
  var mark = el("rect", { fill: "none", stroke: "#000", "stroke-width": 1.5, visibility: "hidden" }, chart2.over);
  svg.addEventListener("mousemove", function (evt) {
    var p = C.local(svg, evt);
    if (p[0] < chart2.left || p[0] > chart2.right || p[1] < chart2.top || p[1] > chart2.bottom) {
      C.hideTip(); mark.setAttribute("visibility", "hidden"); return;
    }
    var t = chart2.ix(p[0]);
    var v = chart2.y[0] + (chart2.bottom - p[1]) / (chart2.bottom - chart2.top) * (chart2.y[1] - chart2.y[0]);
    var c = nearest(T, t), r = nearest(P, v);
    var x0 = chart2.sx(T[c] - hT), x1 = chart2.sx(T[c] + hT), y0 = chart2.sy(P[r] + hP), y1 = chart2.sy(P[r] - hP);
    mark.setAttribute("x", x0); mark.setAttribute("y", y0); mark.setAttribute("width", Math.max(x1 - x0, 1));
    mark.setAttribute("height", Math.max(y1 - y0, 1)); mark.setAttribute("visibility", "visible");
    C.showTip(evt, cellHtml(r, c));
  });
  svg.addEventListener("mouseleave", function () { C.hideTip(); mark.setAttribute("visibility", "hidden"); });
})();
