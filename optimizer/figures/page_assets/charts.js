// Shared by the report pages (optimizer/page.py): SVG charts with axes, scales and series.
(function () {
  "use strict";
  var NS = "http://www.w3.org/2000/svg";
  var PHASE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
               "#bcbd22", "#17becf"];

  function el(name, attrs, parent) {
    var node = document.createElementNS(NS, name);
    for (var k in attrs) { if (attrs[k] !== undefined && attrs[k] !== null) node.setAttribute(k, attrs[k]); }
    if (parent) parent.appendChild(node);
    return node;
  }
  function fmt(v, digits) { return v === null || v === undefined ? "-" : Number(v).toFixed(digits); }
  function finite(v) { return v !== null && v !== undefined && isFinite(v); }
  function extent(arrays) {
    var lo = Infinity, hi = -Infinity;
    arrays.forEach(function (a) { (a || []).forEach(function (v) { if (finite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }); });
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-12) { lo -= 0.5; hi += 0.5; }
    return [lo, hi];
  }
  function ticks(lo, hi, count) {
    var step = Math.pow(10, Math.floor(Math.log10((hi - lo) / count)));
    var err = (hi - lo) / count / step;
    if (err >= 7.5) step *= 10; else if (err >= 3.5) step *= 5; else if (err >= 1.5) step *= 2;
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(Math.abs(v) < 1e-12 * step ? 0 : v);
    return { values: out, digits: Math.max(0, -Math.floor(Math.log10(step) + 1e-9)) };
  }

  // ---------------------------------------------------------------- a chart: axes, scales, series
  function Chart(svg, opts) {
    this.svg = svg;
    this.w = opts.width; this.h = opts.height;
    var m = opts.margin || { left: 58, right: 12, top: 24, bottom: 40 };
    this.left = m.left; this.right = this.w - m.right; this.top = m.top; this.bottom = this.h - m.bottom;
    svg.setAttribute("width", this.w); svg.setAttribute("height", this.h);
    svg.setAttribute("viewBox", "0 0 " + this.w + " " + this.h);
    var pad = function (r, f) { var d = (r[1] - r[0]) * f; return [r[0] - d, r[1] + d]; };
    this.x = opts.padX === false ? opts.x : pad(opts.x, 0.02);
    this.y = opts.padY === false ? opts.y : pad(opts.y, 0.05);
    if (opts.equal) {  // one metre as long across as up
      var sx = (this.right - this.left) / (this.x[1] - this.x[0]), sy = (this.bottom - this.top) / (this.y[1] - this.y[0]);
      var s = Math.min(sx, sy), cx = (this.x[0] + this.x[1]) / 2, cy = (this.y[0] + this.y[1]) / 2;
      var hx = (this.right - this.left) / s / 2, hy = (this.bottom - this.top) / s / 2;
      this.x = [cx - hx, cx + hx]; this.y = [cy - hy, cy + hy];
    }
    var d = svg.dataset;
    d.x0 = this.x[0]; d.x1 = this.x[1]; d.y0 = this.y[0]; d.y1 = this.y[1];
    d.left = this.left; d.right = this.right; d.top = this.top; d.bottom = this.bottom;
    this.clipId = "clip-" + svg.id;
    var clip = el("clipPath", { id: this.clipId }, el("defs", {}, svg));
    el("rect", { x: this.left, y: this.top, width: this.right - this.left, height: this.bottom - this.top }, clip);
    this.axes(opts);
    this.plot = el("g", { "clip-path": "url(#" + this.clipId + ")" }, svg);
    this.over = el("g", {}, svg);
  }
  Chart.prototype.sx = function (v) { return this.left + (v - this.x[0]) / (this.x[1] - this.x[0]) * (this.right - this.left); };
  Chart.prototype.sy = function (v) { return this.bottom - (v - this.y[0]) / (this.y[1] - this.y[0]) * (this.bottom - this.top); };
  Chart.prototype.ix = function (px) { return this.x[0] + (px - this.left) / (this.right - this.left) * (this.x[1] - this.x[0]); };
  Chart.prototype.axes = function (opts) {
    var svg = this.svg, self = this;
    var grid = el("g", { "class": "grid" }, svg), axis = el("g", { "class": "axis" }, svg);
    var tx = ticks(this.x[0], this.x[1], opts.xTicks || 8), ty = ticks(this.y[0], this.y[1], opts.yTicks || 5);
    tx.values.forEach(function (v) {
      var px = self.sx(v);
      el("line", { x1: px, x2: px, y1: self.top, y2: self.bottom }, grid);
      el("line", { x1: px, x2: px, y1: self.bottom, y2: self.bottom + 4 }, axis);
      el("text", { x: px, y: self.bottom + 16, "text-anchor": "middle" }, axis).textContent = v.toFixed(tx.digits);
    });
    ty.values.forEach(function (v) {
      var py = self.sy(v);
      el("line", { x1: self.left, x2: self.right, y1: py, y2: py }, grid);
      el("line", { x1: self.left - 4, x2: self.left, y1: py, y2: py }, axis);
      el("text", { x: self.left - 6, y: py + 4, "text-anchor": "end" }, axis).textContent = v.toFixed(ty.digits);
    });
    el("rect", { x: this.left, y: this.top, width: this.right - this.left, height: this.bottom - this.top,
                 fill: "none", stroke: "#888" }, axis);
    el("text", { "class": "label", x: (this.left + this.right) / 2, y: this.h - 6, "text-anchor": "middle" }, svg).textContent = opts.xLabel;
    el("text", { "class": "label", transform: "translate(13," + (this.top + this.bottom) / 2 + ") rotate(-90)",
                 "text-anchor": "middle" }, svg).textContent = opts.yLabel;
    if (opts.title) el("text", { "class": "title", x: this.left, y: 15 }, svg).textContent = opts.title;
  };
  Chart.prototype.path = function (xs, ys, mask) {
    var d = "", pen = false;
    for (var i = 0; i < xs.length; i++) {
      var ok = finite(xs[i]) && finite(ys[i]) && (!mask || mask(i));
      if (!ok) { pen = false; continue; }
      d += (pen ? "L" : "M") + this.sx(xs[i]).toFixed(1) + " " + this.sy(ys[i]).toFixed(1);
      pen = true;
    }
    return d;
  };
  Chart.prototype.line = function (xs, ys, attrs, mask) {
    attrs = Object.assign({ fill: "none", "stroke-width": 1.5 }, attrs, { d: this.path(xs, ys, mask) });
    return el("path", attrs, this.plot);
  };
  Chart.prototype.area = function (xs, lo, hi, attrs) {  // filled between lo and hi, broken where either is null
    var parts = [], cur = [];
    for (var i = 0; i <= xs.length; i++) {
      if (i < xs.length && finite(lo[i]) && finite(hi[i]) && finite(xs[i])) { cur.push(i); continue; }
      if (cur.length > 1) parts.push(cur);
      cur = [];
    }
    var self = this, d = "";
    parts.forEach(function (p) {
      d += "M" + p.map(function (i) { return self.sx(xs[i]).toFixed(1) + " " + self.sy(hi[i]).toFixed(1); }).join("L");
      d += "L" + p.slice().reverse().map(function (i) { return self.sx(xs[i]).toFixed(1) + " " + self.sy(lo[i]).toFixed(1); }).join("L") + "Z";
    });
    return el("path", Object.assign({ d: d, stroke: "none" }, attrs), this.plot);
  };
  Chart.prototype.hline = function (v, attrs) {
    return el("line", Object.assign({ x1: this.left, x2: this.right, y1: this.sy(v), y2: this.sy(v) }, attrs), this.plot);
  };
  Chart.prototype.legend = function (items) {  // on a white box in the plot's top left corner
    var g = el("g", {}, this.svg), x = this.left + 6, y = this.top + 12, self = this, widest = x;
    var box = el("rect", { x: this.left + 2, y: this.top + 2, fill: "#fff", "fill-opacity": 0.85, stroke: "#ddd" }, g);
    items.forEach(function (it) {
      el("line", { x1: x, x2: x + 18, y1: y - 4, y2: y - 4, stroke: it.colour, "stroke-width": it.width || 2,
                   "stroke-dasharray": it.dash || null, opacity: it.opacity || 1 }, g);
      var t = el("text", { x: x + 22, y: y }, g); t.textContent = it.label;
      x += 30 + 6.2 * it.label.length;
      widest = Math.max(widest, x);
      if (x > self.right - 120) { x = self.left + 6; y += 14; }
    });
    if (x === self.left + 6) y -= 14;  // the last row is empty
    box.setAttribute("width", widest - self.left - 4); box.setAttribute("height", y - self.top + 5);
  };
  Chart.prototype.phaseSpans = function (run) {  // light bands under the time figures, one per phase
    var self = this, start = 0;
    for (var i = 1; i <= run.t.length; i++) {
      if (i === run.t.length || run.phase[i] !== run.phase[start]) {
        var x0 = self.sx(run.t[start]), x1 = self.sx(run.t[i - 1]);
        el("rect", { x: x0, y: self.top, width: Math.max(x1 - x0, 0), height: self.bottom - self.top,
                     fill: PHASE[run.phase[start] % PHASE.length], opacity: 0.06 }, self.plot);
        start = i;
      }
    }
  };

  // the page's one tooltip, beside the pointer and inside the window
  function showTip(evt, htmlText) {
    var tip = document.getElementById("tooltip");
    tip.innerHTML = htmlText;
    tip.style.display = "block";
    var x = evt.clientX + 14, y = evt.clientY + 14, w = tip.offsetWidth, h = tip.offsetHeight;
    if (x + w > window.innerWidth - 4) x = evt.clientX - w - 14;
    if (y + h > window.innerHeight - 4) y = evt.clientY - h - 14;
    tip.style.left = Math.max(x, 2) + "px";
    tip.style.top = Math.max(y, 2) + "px";
  }
  function hideTip() { document.getElementById("tooltip").style.display = "none"; }
  function local(node, evt) { var r = node.getBoundingClientRect(); return [evt.clientX - r.left, evt.clientY - r.top]; }

  window.McsynthCharts = { el: el, fmt: fmt, finite: finite, extent: extent, ticks: ticks, Chart: Chart,
                           showTip: showTip, hideTip: hideTip, local: local };
})();
