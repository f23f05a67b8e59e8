"""The script of report.html, inline in the page (nothing fetched): sorting and filtering the
results table; zooming the time axis of a scenario's plots (drag across a plot, double-click to
zoom out, a link or the address's ``#zoom=NAME:T0-T1``); the values under the pointer.

Zooming stretches each panel's ``g.zoomed`` along x (its strokes do not scale), moves what
carries ``data-px`` and redraws the x ticks; the root's ``data-t0``/``data-t1`` say the range
shown. The values under the pointer are read back from the polylines' points with the panel's
scales (``data-y0`` ...), and named where a series says what its values mean (gears, modes)."""

SCRIPT = r"""
(function () {
  "use strict";
  const NS = "http://www.w3.org/2000/svg";
  function niceTicks(lo, hi, n) {
    const raw = (hi - lo) / Math.max(1, n), mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map(m => m * mag).find(s => s >= raw * (1 - 1e-9));
    const out = [];
    const first = Math.ceil(lo / step - 1e-9), last = Math.floor(hi / step + 1e-9);
    for (let i = first; i <= last; i++) out.push(i * step);
    return [step, out];
  }
  function fmt(v, step) {
    if (Math.abs(v) < step * 1e-6) return "0";
    return v.toFixed(Math.max(0, -Math.floor(Math.log10(step) + 1e-9)));
  }
  function el(tag, attrs) {
    const e = document.createElementNS(NS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    return e;
  }
  function scales(svg) {
    const d = svg.dataset;
    return {x0: +d.x0, x1: +d.x1, bx: +d.bx, bw: +d.bw,
            t0: d.t0 === undefined ? +d.x0 : +d.t0, t1: d.t1 === undefined ? +d.x1 : +d.t1};
  }
  function zoom(svg, t0, t1) {
    const s = scales(svg);
    if (!(t1 > t0)) { t0 = s.x0; t1 = s.x1; }
    t0 = Math.max(t0, s.x0); t1 = Math.min(t1, s.x1);
    if (!(t1 > t0)) { t0 = s.x0; t1 = s.x1; }
    const k = (s.x1 - s.x0) / (t1 - t0), p0 = s.bx + (t0 - s.x0) / (s.x1 - s.x0) * s.bw;
    svg.dataset.t0 = t0; svg.dataset.t1 = t1;
    const m = "matrix(" + k + ",0,0,1," + (s.bx - p0 * k) + ",0)";
    svg.querySelectorAll("g.zoomed").forEach(g => g.setAttribute("transform", m));
    svg.querySelectorAll("[data-px]").forEach(e =>
      e.setAttribute(e.tagName === "circle" ? "cx" : "x", s.bx + (+e.dataset.px - p0) * k));
    const [step, ticks] = niceTicks(t0, t1, +svg.dataset.ticks);
    const X = t => s.bx + (t - t0) / (t1 - t0) * s.bw;
    svg.querySelectorAll("g.panel").forEach(g => {
      const grid = g.querySelector("g.xgrid"), by = +g.dataset.by, bh = +g.dataset.bh;
      grid.replaceChildren(...ticks.map(t => el("line",
        {x1: X(t), y1: by, x2: X(t), y2: by + bh, stroke: "#ddd"})));
    });
    const xt = svg.querySelector("g.xticks");
    if (xt) xt.replaceChildren(...ticks.map(t => {
      const e = el("text", {"class": "xtick", x: X(t), y: xt.dataset.y, "text-anchor": "middle"});
      e.textContent = fmt(t, step);
      return e;
    }));
  }
  function points(line) {
    if (!line._pts) {
      const xs = [], ys = [];
      for (const p of line.getAttribute("points").trim().split(/\s+/)) {
        const [a, b] = p.split(","); xs.push(+a); ys.push(+b);
      }
      line._pts = [xs, ys];
    }
    return line._pts;
  }
  function valueAt(line, px) {
    const [xs, ys] = points(line);
    if (!xs.length || px < xs[0] || px > xs[xs.length - 1]) return null;
    let lo = 0, hi = xs.length - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (xs[mid] <= px) lo = mid; else hi = mid; }
    return ys[px - xs[lo] <= xs[hi] - px ? lo : hi];
  }
  function svgX(svg, ev) {
    const pt = svg.createSVGPoint(); pt.x = ev.clientX; pt.y = ev.clientY;
    return pt.matrixTransform(svg.getScreenCTM().inverse()).x;
  }
  const tip = document.getElementById("tip");
  function hover(svg, ev) {
    const hit = ev.target.closest ? ev.target.closest("rect.hit") : null;
    if (!hit) { tip.hidden = true; return; }
    const s = scales(svg), g = hit.parentNode, x = svgX(svg, ev);
    const t = s.t0 + (x - s.bx) / s.bw * (s.t1 - s.t0);
    const px = s.bx + (t - s.x0) / (s.x1 - s.x0) * s.bw;  // where t is in the points
    const y0 = +g.dataset.y0, y1 = +g.dataset.y1, by = +g.dataset.by, bh = +g.dataset.bh;
    const unit = g.dataset.ylabel ? "   (" + g.dataset.ylabel + ")" : "";
    const lines = ["t = " + t.toFixed(3) + " s" + unit];
    g.querySelectorAll("polyline.series").forEach(line => {
      const yp = valueAt(line, px);
      if (yp === null) return;
      let v = y0 + (by + bh - yp) / bh * (y1 - y0), text = v.toPrecision(4);
      if (line.dataset.names) {
        const n = JSON.parse(line.dataset.names)[Math.round(v - +line.dataset.offset)];
        text = n === undefined ? "–" : n;
      }
      lines.push(line.dataset.label + ": " + text);
    });
    tip.textContent = lines.join("\n");
    tip.hidden = false;
    tip.style.left = (ev.clientX + 14) + "px"; tip.style.top = (ev.clientY + 10) + "px";
    let cur = svg.querySelector("line.cursor");
    if (!cur) {
      cur = el("line", {"class": "cursor", stroke: "#555", "stroke-dasharray": "3 3"});
      svg.appendChild(cur);
    }
    const top = svg.querySelector("g.panel"), panels = svg.querySelectorAll("g.panel");
    const last = panels[panels.length - 1];
    cur.setAttribute("x1", x); cur.setAttribute("x2", x);
    cur.setAttribute("y1", top.dataset.by);
    cur.setAttribute("y2", +last.dataset.by + +last.dataset.bh);
  }
  document.querySelectorAll("svg.plot").forEach(svg => {
    let start = null, band = null;
    svg.addEventListener("mousemove", ev => {
      hover(svg, ev);
      if (start !== null && band) {
        const x = svgX(svg, ev);
        band.setAttribute("x", Math.min(start, x)); band.setAttribute("width", Math.abs(x - start));
      }
    });
    svg.addEventListener("mouseleave", () => { tip.hidden = true; });
    svg.addEventListener("mousedown", ev => {
      if (!ev.target.closest("rect.hit")) return;
      ev.preventDefault();
      start = svgX(svg, ev);
      const top = svg.querySelector("g.panel"), panels = svg.querySelectorAll("g.panel");
      const last = panels[panels.length - 1];
      band = el("rect", {x: start, width: 0, y: top.dataset.by, fill: "#1f77b4",
                         "fill-opacity": 0.15,
                         height: +last.dataset.by + +last.dataset.bh - +top.dataset.by});
      svg.appendChild(band);
    });
    window.addEventListener("mouseup", ev => {
      if (start === null) return;
      const x = svgX(svg, ev), s = scales(svg);
      if (band) band.remove();
      if (Math.abs(x - start) > 4) {
        const T = p => s.t0 + (p - s.bx) / s.bw * (s.t1 - s.t0);
        zoom(svg, T(Math.min(start, x)), T(Math.max(start, x)));
      }
      start = null; band = null;
    });
    svg.addEventListener("dblclick", () => zoom(svg, NaN, NaN));
  });
  function fromHash() {
    const m = /^#zoom=(.+):([-0-9.e]+)-([-0-9.e]+)$/.exec(location.hash);
    if (!m) return;
    const name = decodeURIComponent(m[1]);
    const svg = Array.from(document.querySelectorAll("svg.plot"))
      .find(s => s.dataset.name === name);
    if (!svg) return;
    zoom(svg, +m[2], +m[3]);
    svg.scrollIntoView({block: "start"});
  }
  window.addEventListener("hashchange", fromHash);
  fromHash();
  // the results table: click a header to sort by it, type to filter its rows
  const table = document.querySelector("table.results");
  if (table) {
    const body = table.tBodies[0];
    table.querySelectorAll("thead th").forEach((th, col) => th.addEventListener("click", () => {
      const asc = !th.classList.contains("asc");
      table.querySelectorAll("thead th").forEach(h => h.classList.remove("asc", "desc"));
      th.classList.add(asc ? "asc" : "desc");
      const key = r => r.cells[col].textContent.trim();
      const rows = Array.from(body.rows).sort((a, b) => {
        const x = key(a), y = key(b), nx = parseFloat(x), ny = parseFloat(y);
        const c = !isNaN(nx) && !isNaN(ny)
          ? nx - ny : x.localeCompare(y, undefined, {numeric: true});
        return asc ? c : -c;
      });
      body.append(...rows);
    }));
    const filter = document.getElementById("filter");
    filter.addEventListener("input", () => {
      const words = filter.value.toLowerCase().split(/\s+/).filter(Boolean);
      for (const r of body.rows) {
        const text = r.textContent.toLowerCase();
        r.hidden = !words.every(w => text.includes(w));
      }
    });
  }
})();
"""
