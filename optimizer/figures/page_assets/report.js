// The report page's figures, drawn as SVG from the data the page carries (optimizer/page.py).
// One clock (the slider, or play) moves the motion and the cursors of every figure; hovering a
// figure shows the nearest sample's numbers.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("report-data").textContent);
  var runs = data.runs;
  var PHASE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
               "#bcbd22", "#17becf"];
  var CONTACT = ["#d62728", "#9467bd", "#8c564b", "#17becf", "#bcbd22", "#e377c2"];
  var RUN_DASH = ["", "6 3", "2 2", "8 3 2 3"];

  var C = window.McsynthCharts, el = C.el, fmt = C.fmt, finite = C.finite, extent = C.extent, Chart = C.Chart;
  var showTip = C.showTip, hideTip = C.hideTip, local = C.local;

  // ---------------------------------------------------------------- samples and time
  function lastAtOrBefore(ts, t) {  // the last sample index with ts[i] <= t (0 before the start)
    var lo = 0, hi = ts.length - 1;
    if (t <= ts[0]) return 0;
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (ts[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  }
  function nearestInTime(run, t) {
    var i = lastAtOrBefore(run.t, t), j = Math.min(i + 1, run.t.length - 1);
    return Math.abs(run.t[j] - t) < Math.abs(t - run.t[i]) ? j : i;
  }
  function state(run, t) {  // the run at time t: interpolated inside a phase, as the animation does
    var i = lastAtOrBefore(run.t, t), j = Math.min(i + 1, run.t.length - 1);
    var span = run.t[j] - run.t[i];
    var w = span > 0 && run.phase[i] === run.phase[j] ? Math.min(Math.max((t - run.t[i]) / span, 0), 1) : 0;
    var mix = function (a) { return finite(a[i]) && finite(a[j]) ? (1 - w) * a[i] + w * a[j] : a[w > 0.5 ? j : i]; };
    return { i: i, j: j, w: w, near: w > 0.5 ? j : i, x: mix(run.x), z: mix(run.z), s: mix(run.s), speed: mix(run.speed) };
  }

  function sampleHtml(run, k) {
    var rows = ["<b>" + run.label + "</b> sample " + k + ", phase " + run.phases[run.phase[k]],
                "t = " + fmt(run.t[k], 3) + " s, s = " + fmt(run.s[k], 4) + " m, speed = " + fmt(run.speed[k], 3) + " m/s"];
    Object.keys(run.contacts).forEach(function (name) {
      var c = run.contacts[name];
      if (!finite(c.fn[k])) return;
      rows.push(name + ": f.n = " + fmt(c.fn[k], 1) + " N, f.t = " + fmt(c.ft[k], 1) + " N, margin " +
                fmt(c.margin[k], 1) + " N (" + c.row[k] + ")");
    });
    if (run.tension && finite(run.tension[k])) rows.push("tension = " + fmt(run.tension[k], 1) + " N");
    return rows.join("<br>");
  }
  // hover: nearest sample by time (time figures) or on the plane (portrait, scene)
  function hoverByTime(chart) {
    var mark = el("g", {}, chart.over);
    chart.svg.addEventListener("mousemove", function (evt) {
      var p = local(chart.svg, evt);
      if (p[0] < chart.left || p[0] > chart.right) { hideTip(); return; }
      var t = chart.ix(p[0]);
      var html = runs.map(function (run) { return sampleHtml(run, nearestInTime(run, t)); }).join("<hr>");
      showTip(evt, html);
    });
    chart.svg.addEventListener("mouseleave", hideTip);
    return mark;
  }
  function hoverOnPlane(chart, xKey, yKey) {
    chart.svg.addEventListener("mousemove", function (evt) {
      var p = local(chart.svg, evt), best = null;
      runs.forEach(function (run, r) {
        for (var k = 0; k < run.t.length; k++) {
          if (!finite(run[xKey][k]) || !finite(run[yKey][k])) continue;
          var dx = chart.sx(run[xKey][k]) - p[0], dy = chart.sy(run[yKey][k]) - p[1], d = dx * dx + dy * dy;
          if (best === null || d < best.d) best = { d: d, r: r, k: k };
        }
      });
      if (best === null || best.d > 40 * 40) { hideTip(); return; }
      showTip(evt, sampleHtml(runs[best.r], best.k));
    });
    chart.svg.addEventListener("mouseleave", hideTip);
  }

  // ---------------------------------------------------------------- the figures
  var updaters = [];
  if (!runs.length) { document.getElementById("motion").textContent = "no samples to show"; return; }
  var t0 = Math.min.apply(null, runs.map(function (r) { return r.t[0]; }));
  var t1 = Math.max.apply(null, runs.map(function (r) { return r.t[r.t.length - 1]; }));
  var contactNames = Object.keys(runs[0].contacts);
  var contactColour = {};
  contactNames.forEach(function (n, k) { contactColour[n] = CONTACT[k % CONTACT.length]; });

  // the motion: path, contacts, force sets, body, arrows
  (function scene() {
    var svg = document.getElementById("scene");
    var xs = [data.scene.path.map(function (p) { return p[0]; })], zs = [data.scene.path.map(function (p) { return p[1]; })];
    var weight = runs[0].weight, biggest = weight;
    runs.forEach(function (run) {
      contactNames.forEach(function (n) { biggest = Math.max(biggest, run.contacts[n].peak); });
      xs.push(run.x); zs.push(run.z);
      if (run.body) {
        run.body.segments.forEach(function (seg) { for (var q = 0; q < seg.length; q += 2) { xs.push([seg[q]]); zs.push([seg[q + 1]]); } });
        run.body.head.forEach(function (h) { xs.push([h[0] - run.body.radius, h[0] + run.body.radius]); zs.push([h[1] + run.body.radius]); });
      }
    });
    contactNames.forEach(function (n) { var c = runs[0].contacts[n]; xs.push([c.position[0]]); zs.push([c.position[1]]); });
    var ex = extent(xs), ez = extent(zs);
    var scale = 0.35 * Math.max(ex[1] - ex[0], ez[1] - ez[0]) / biggest;  // [m/N]
    contactNames.forEach(function (n) {
      var c = runs[0].contacts[n];
      c.cone.forEach(function (f) { xs.push([c.position[0] + scale * f[0]]); zs.push([c.position[1] + scale * f[1]]); });
    });
    ex = extent(xs); ez = extent(zs);
    ez[1] += 0.12 * (ez[1] - ez[0]);
    var chart = new Chart(svg, { width: 440, height: 400, x: ex, y: ez, equal: true, xLabel: "x [m]", yLabel: "z [m]",
                                 title: "the motion: forces on the body, " + fmt(scale * weight, 2) + " m per body weight" });
    svg.dataset.arrowScale = scale;
    el("path", { d: chart.path(xs[0], zs[0]), stroke: "#bbb", fill: "none", "stroke-width": 1 }, chart.plot);
    runs[0].phases.forEach(function (_, k) {
      chart.line(runs[0].x, runs[0].z, { stroke: PHASE[k % PHASE.length], "stroke-width": 1.5, opacity: 0.6 },
                 function (i) { return runs[0].phase[i] === k; });
    });
    var defs = el("defs", {}, svg);
    var cones = {};
    contactNames.forEach(function (n) {
      var c = runs[0].contacts[n], col = contactColour[n];
      var marker = el("marker", { id: "head-" + n, viewBox: "0 0 10 10", refX: 9, refY: 5, markerWidth: 5, markerHeight: 5,
                                  orient: "auto-start-reverse" }, defs);
      el("path", { d: "M0 0L10 5L0 10z", fill: col }, marker);
      var pts = c.cone.map(function (f) { return chart.sx(c.position[0] + scale * f[0]).toFixed(1) + "," + chart.sy(c.position[1] + scale * f[1]).toFixed(1); });
      cones[n] = el("polygon", { points: pts.join(" "), fill: col, "fill-opacity": 0.13, stroke: col, "stroke-opacity": 0.5,
                                 "stroke-width": 0.8, visibility: "hidden" }, chart.plot);
      var px = chart.sx(c.position[0]), py = chart.sy(c.position[1]);
      el("rect", { x: px - 3.5, y: py - 3.5, width: 7, height: 7, fill: "#222" }, chart.plot);
      if (c.kind === "surface") {
        var tx = c.tangent[0] * 0.06, tz = c.tangent[1] * 0.06;
        el("line", { x1: chart.sx(c.position[0] - tx), y1: chart.sy(c.position[1] - tz), x2: chart.sx(c.position[0] + tx),
                     y2: chart.sy(c.position[1] + tz), stroke: "#222", "stroke-width": 3 }, chart.plot);
      }
      el("text", { x: px + 6, y: py + 14 }, chart.plot).textContent = n;
    });
    var bodies = runs.map(function (run, r) {
      var g = el("g", { opacity: r === 0 ? 1 : 0.5 }, chart.plot);
      var arrows = {};
      contactNames.forEach(function (n) {
        arrows[n] = el("line", { stroke: contactColour[n], "stroke-width": 2.5, "marker-end": "url(#head-" + n + ")",
                                 "stroke-dasharray": RUN_DASH[r % RUN_DASH.length] || null, visibility: "hidden",
                                 "class": "arrow", "data-contact": n }, g);
      });
      var body = run.body ? el("path", { stroke: "#262626", "stroke-width": 2.6, fill: "none", "stroke-linecap": "round",
                                         "stroke-dasharray": RUN_DASH[r % RUN_DASH.length] || null }, g) : null;
      var head = run.body ? el("circle", { r: run.body.radius * (chart.right - chart.left) / (chart.x[1] - chart.x[0]),
                                           fill: "#f4f4f4", stroke: "#262626", "stroke-width": 1.8 }, g) : null;
      var com = el("circle", { id: "com-" + r, r: 5, fill: "#fff", stroke: "#000", "stroke-width": 2 }, g);
      return { arrows: arrows, body: body, head: head, com: com };
    });
    var label = el("text", { id: "scene-label", x: chart.left + 8, y: chart.top + 16 }, chart.over);
    updaters.push(function (t) {
      runs.forEach(function (run, r) {
        var st = state(run, t), b = bodies[r], k = st.near;
        b.com.setAttribute("cx", chart.sx(st.x)); b.com.setAttribute("cy", chart.sy(st.z));
        if (run.body) {
          var a = run.body.segments[st.i], c = run.body.segments[st.j], d = "";
          for (var q = 0; q < a.length; q += 4) {
            var p = [0, 1, 2, 3].map(function (o) { return (1 - st.w) * a[q + o] + st.w * c[q + o]; });
            d += "M" + chart.sx(p[0]).toFixed(1) + " " + chart.sy(p[1]).toFixed(1) + "L" + chart.sx(p[2]).toFixed(1) + " " + chart.sy(p[3]).toFixed(1);
          }
          b.body.setAttribute("d", d);
          var h0 = run.body.head[st.i], h1 = run.body.head[st.j];
          b.head.setAttribute("cx", chart.sx((1 - st.w) * h0[0] + st.w * h1[0]));
          b.head.setAttribute("cy", chart.sy((1 - st.w) * h0[1] + st.w * h1[1]));
        }
        contactNames.forEach(function (n) {
          var c = run.contacts[n], on = finite(c.fx[k]), arrow = b.arrows[n];
          arrow.setAttribute("visibility", on ? "visible" : "hidden");
          if (r === 0) cones[n].setAttribute("visibility", on ? "visible" : "hidden");
          if (!on) return;
          arrow.setAttribute("x1", chart.sx(c.position[0])); arrow.setAttribute("y1", chart.sy(c.position[1]));
          arrow.setAttribute("x2", chart.sx(c.position[0] + scale * c.fx[k]));
          arrow.setAttribute("y2", chart.sy(c.position[1] + scale * c.fz[k]));
        });
        if (r === 0) label.textContent = "t = " + fmt(t, 3) + " s   " + run.phases[run.phase[k]];
      });
    });
    hoverOnPlane(chart, "x", "z");
  })();

  // the phase portrait
  (function portrait() {
    var svg = document.getElementById("portrait");
    var sx = runs.map(function (r) { return r.s; }), sy = runs.map(function (r) { return r.speed; });
    runs.forEach(function (r) { if (r.band) { sx.push(r.band.s); sy.push(r.band.lo); sy.push(r.band.hi); } });
    var chart = new Chart(svg, { width: 560, height: 400, x: extent(sx), y: extent(sy), xLabel: "path parameter s [m]",
                                 yLabel: "CoM speed along the path [m/s]", title: "phase portrait" });
    var items = [];
    var band = runs[0].band;
    var wide = band && band.lo.some(function (v, i) { return finite(v) && finite(band.hi[i]) && band.hi[i] - v > 1e-3 * Math.abs(band.hi[i]); });
    if (wide) {  // a walk with fixed apex speeds has a band of no width: nothing to shade or list
      chart.area(band.s, band.lo, band.hi, { fill: "#000", "fill-opacity": 0.1 });
      items.push({ label: "feasible band", colour: "#ccc", width: 8 });
    }
    runs.forEach(function (run, r) {
      run.phases.forEach(function (name, k) {
        chart.line(run.s, run.speed, { stroke: PHASE[k % PHASE.length], "stroke-dasharray": RUN_DASH[r % RUN_DASH.length] || null },
                   function (i) { return run.phase[i] === k; });
        if (r === 0 || runs.length > 1 && k === 0) items.push({ label: runs.length > 1 ? run.label + (r === 0 ? ": " + name : "") : name,
                                                               colour: PHASE[k % PHASE.length], dash: RUN_DASH[r % RUN_DASH.length] });
      });
      run.transitions.forEach(function (tr) {
        el("circle", { cx: chart.sx(tr.s), cy: chart.sy(tr.speed), r: 4.5, fill: "none", stroke: "#000" }, chart.plot);
      });
    });
    chart.legend(items);
    var line = el("line", { y1: chart.top, y2: chart.bottom, stroke: "#000", "stroke-opacity": 0.4 }, chart.over);
    var cursors = runs.map(function (run, r) {
      return el("circle", { id: "cursor-" + r, r: 5.5, fill: "#fff", stroke: "#000", "stroke-width": 2 }, chart.over);
    });
    updaters.push(function (t) {
      runs.forEach(function (run, r) {
        var st = state(run, t);
        cursors[r].setAttribute("cx", chart.sx(st.s)); cursors[r].setAttribute("cy", chart.sy(st.speed));
        if (r === 0) { line.setAttribute("x1", chart.sx(st.s)); line.setAttribute("x2", chart.sx(st.s)); }
      });
    });
    hoverOnPlane(chart, "s", "speed");
  })();

  function timeCursor(chart) {
    var line = el("line", { "class": "time-cursor", y1: chart.top, y2: chart.bottom, stroke: "#000", "stroke-opacity": 0.5 }, chart.over);
    updaters.push(function (t) { line.setAttribute("x1", chart.sx(t)); line.setAttribute("x2", chart.sx(t)); });
  }

  // forces against their limits, one figure per contact
  (function forces() {
    var box = document.getElementById("forces");
    contactNames.forEach(function (n) {
      var svg = el("svg", { id: "forces-" + n, "class": "chart wide" }, box);
      var ys = [], limits = [];
      runs.forEach(function (run) {
        var c = run.contacts[n];
        ys.push(c.fn, c.ft);
        if (c.kind === "surface") ys.push(c.fn.map(function (v) { return finite(v) ? c.mu * v : null; }),
                                          c.fn.map(function (v) { return finite(v) ? -c.mu * v : null; }));
      });
      var c0 = runs[0].contacts[n];
      if (c0.kind === "surface") { limits.push([c0.f_min, "f_min", "2 3"]); if (finite(c0.f_max)) limits.push([c0.f_max, "f_max", "6 3"]); }
      else { c0.normal_force.forEach(function (v) { limits.push([v, "normal limit", "6 3"]); });
             c0.tangential_force.forEach(function (v) { limits.push([v, "tangential limit", "2 3"]); }); }
      var ey = extent(ys.concat([limits.map(function (l) { return l[0]; }).filter(function (v) { return Math.abs(v) < 5 * runs[0].weight; })]));
      var chart = new Chart(svg, { width: 1000, height: 210, x: [t0, t1], y: ey, xLabel: "time t [s]", yLabel: n + " [N]",
                                   title: n + ": normal and tangential force (margin: to the nearest limit)" });
      chart.phaseSpans(runs[0]);
      if (c0.kind === "surface") {
        chart.area(runs[0].t, c0.fn.map(function (v) { return finite(v) ? -c0.mu * v : null; }),
                   c0.fn.map(function (v) { return finite(v) ? c0.mu * v : null; }), { fill: "#ff7f0e", "fill-opacity": 0.15 });
      }
      limits.forEach(function (l) { chart.hline(l[0], { stroke: l[1].indexOf("tangential") >= 0 ? "#ff7f0e" : "#1f77b4", "stroke-width": 1, "stroke-dasharray": l[2] }); });
      var items = [];
      runs.forEach(function (run, r) {
        var c = run.contacts[n], dash = RUN_DASH[r % RUN_DASH.length] || null, tag = runs.length > 1 ? run.label + ": " : "";
        chart.line(run.t, c.fn, { stroke: "#1f77b4", "stroke-dasharray": dash });
        chart.line(run.t, c.ft, { stroke: "#ff7f0e", "stroke-dasharray": dash });
        items.push({ label: tag + "normal f.n", colour: "#1f77b4", dash: dash }, { label: tag + "tangential f.t", colour: "#ff7f0e", dash: dash });
      });
      if (c0.kind === "surface") items.push({ label: "friction limit +-mu f.n", colour: "#ff7f0e", width: 8, opacity: 0.3 });
      chart.legend(items);
      timeCursor(chart);
      hoverByTime(chart);
    });
  })();

  // the tension against its feasible interval
  (function tension() {
    var withTension = runs.filter(function (r) { return r.tension; });
    var svg = document.getElementById("tension");
    if (!withTension.length) { document.getElementById("tension-section").style.display = "none"; return; }
    var ys = withTension.map(function (r) { return r.tension; }), run0 = withTension[0];
    var ti = run0.tension_interval, lim = run0.tension_limits;
    if (ti) { ys.push(ti.lo.filter(function (v, i) { return finite(v) && finite(ti.hi[i]) && v <= ti.hi[i]; }));
              ys.push(ti.hi.filter(function (v, i) { return finite(v) && finite(ti.lo[i]) && ti.lo[i] <= v; })); }
    if (lim) ys.push(lim);
    var chart = new Chart(svg, { width: 1000, height: 240, x: [t0, t1], y: extent(ys), xLabel: "time t [s]",
                                 yLabel: "tension f_t [N]", title: "internal tension (f_t > 0 pushes the contacts apart)" });
    chart.phaseSpans(run0);
    var items = [];
    if (ti) {
      var ok = ti.lo.map(function (v, i) { return finite(v) && finite(ti.hi[i]) && v <= ti.hi[i]; });
      chart.area(ti.t, ti.lo.map(function (v, i) { return ok[i] ? v : null; }), ti.hi.map(function (v, i) { return ok[i] ? v : null; }),
                 { fill: "#2ca02c", "fill-opacity": 0.2 });
      items.push({ label: "feasible tension", colour: "#2ca02c", width: 8, opacity: 0.4 });
    }
    if (lim) { lim.forEach(function (v) { chart.hline(v, { stroke: "#d62728", "stroke-dasharray": "6 3", "stroke-width": 1 }); });
               items.push({ label: "tension limits", colour: "#d62728", dash: "6 3", width: 1 }); }
    withTension.forEach(function (run, r) {
      chart.line(run.t, run.tension, { stroke: "#000", "stroke-dasharray": RUN_DASH[r % RUN_DASH.length] || null });
      items.push({ label: (withTension.length > 1 ? run.label + ": " : "") + "tension f_t", colour: "#000", dash: RUN_DASH[r % RUN_DASH.length] });
    });
    chart.legend(items);
    timeCursor(chart);
    hoverByTime(chart);
  })();

  // ---------------------------------------------------------------- the clock
  var slider = document.getElementById("slider"), clock = document.getElementById("clock");
  var button = document.getElementById("play");
  slider.min = t0; slider.max = t1; slider.step = "any"; slider.value = t0;
  var now = t0, playing = false, last = null, speed = data.speed || 1;
  function setTime(t) {
    now = Math.min(Math.max(t, t0), t1);
    slider.value = now;
    clock.textContent = "t = " + fmt(now, 3) + " s of " + fmt(t1, 3) + " s" + (speed !== 1 ? " (x" + speed + ")" : "");
    updaters.forEach(function (u) { u(now); });
  }
  function tick(stamp) {
    if (!playing) return;
    if (last !== null) {
      var t = now + (stamp - last) / 1000 * speed;
      if (t >= t1) { setTime(t1); playing = false; button.textContent = "play"; last = null; return; }
      setTime(t);
    }
    last = stamp;
    window.requestAnimationFrame(tick);
  }
  button.addEventListener("click", function () {
    playing = !playing;
    button.textContent = playing ? "pause" : "play";
    last = null;
    if (playing) { if (now >= t1) setTime(t0); window.requestAnimationFrame(tick); }
  });
  slider.addEventListener("input", function () { playing = false; button.textContent = "play"; setTime(parseFloat(slider.value)); });
  setTime(t0);
  window.mcsynthReport = { setTime: setTime, time: function () { return now; }, runs: runs };
})();
