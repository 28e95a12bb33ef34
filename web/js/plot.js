// A small line plot on a 2D canvas. Hand-written rather than a plotting library: five plots of
// one or two series against the frame number need axes, a line and points, nothing more, and no
// plotting library is packaged by Debian (a vendored npm one would add a build-time download).
import {el} from "./dom.js";

const COLORS = ["#2f7fd8", "#d8752f"];

function niceNumber(v) {
  if (!Number.isFinite(v)) return "";
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(2);
  return String(Number(v.toPrecision(4)));
}

/**
 * A y tick label for ticks `step` apart: digits down to a hundredth of the step (at most six
 * significant ones, what the axis has room for), so a series that varies little (the liquid
 * volume) gets three different labels rather than one repeated.
 */
function tickLabel(v, step) {
  if (!Number.isFinite(v)) return "";
  const a = Math.abs(v);
  // The last digit worth showing, as a power of ten.
  const below = Math.max(Math.floor(Math.log10(step)) - 2, a ? Math.floor(Math.log10(a)) - 5 : -10);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) {
    const digits = Math.floor(Math.log10(a)) - below;
    return v.toExponential(Math.min(10, Math.max(1, digits)));
  }
  return String(Number(v.toFixed(Math.min(10, Math.max(0, -below)))));
}

export class LinePlot {
  /** series: [{label, key}] read from each row; x is row.frame. */
  constructor(title, series) {
    this.series = series;
    this.canvas = el("canvas", {class: "plot", width: "420", height: "200"});
    this.legend = el("div", {class: "legend"}, series.map((s, i) =>
      el("span", {class: `swatch swatch-${i}`}, s.label)));
    this.root = el("figure", {class: "plot-box"}, el("figcaption", {}, title), this.canvas, this.legend);
    this.rows = [];
    this.draw();
  }

  setRows(rows) {
    this.rows = rows;
    this.draw();
  }

  points() {
    return this.series.map((s) => this.rows
      .filter((r) => Number.isFinite(r[s.key]))
      .map((r) => [r.frame, r[s.key]]));
  }

  draw() {
    const c = this.canvas;
    const ratio = window.devicePixelRatio || 1;
    const w = c.clientWidth || 420;
    const h = c.clientHeight || 200;
    if (c.width !== Math.round(w * ratio)) c.width = Math.round(w * ratio);
    if (c.height !== Math.round(h * ratio)) c.height = Math.round(h * ratio);
    const g = c.getContext("2d");
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.clearRect(0, 0, w, h);
    const data = this.points();
    const all = data.flat();
    c.dataset.points = String(data.reduce((n, d) => n + d.length, 0));
    const left = 64;
    const right = 10;
    const top = 10;
    const bottom = 28;
    g.strokeStyle = "#9aa4b1";
    g.lineWidth = 1;
    g.strokeRect(left, top, w - left - right, h - top - bottom);
    g.fillStyle = "#5b6572";
    g.font = "11px system-ui, sans-serif";
    if (!all.length) {
      g.fillText("no frames yet", left + 10, top + 20);
      return;
    }
    let [x0, x1] = [Math.min(...all.map((p) => p[0])), Math.max(...all.map((p) => p[0]))];
    let [y0, y1] = [Math.min(...all.map((p) => p[1])), Math.max(...all.map((p) => p[1]))];
    if (x1 === x0) { x0 -= 1; x1 += 1; }
    // A spread below a ten-thousandth of the values is drawn flat: it is rounding (the volume of
    // a closed tank), and its labels would need more digits than the axis has room for.
    if (y1 - y0 <= 1e-4 * Math.max(Math.abs(y0), Math.abs(y1))) {
      y0 = y1 = (y0 + y1) / 2;
      const pad = Math.abs(y0) * 0.1 || 1;
      y0 -= pad;
      y1 += pad;
    }
    const sx = (x) => left + ((x - x0) / (x1 - x0)) * (w - left - right);
    const sy = (y) => top + (1 - (y - y0) / (y1 - y0)) * (h - top - bottom);
    g.textAlign = "right";
    for (const y of [y0, (y0 + y1) / 2, y1]) {
      g.fillText(tickLabel(y, (y1 - y0) / 2), left - 6, sy(y) + 4);
      g.strokeStyle = "#e3e7ec";
      g.beginPath();
      g.moveTo(left + 1, sy(y));
      g.lineTo(w - right - 1, sy(y));
      g.stroke();
    }
    g.textAlign = "center";
    for (const x of [x0, Math.round((x0 + x1) / 2), x1]) g.fillText(niceNumber(x), sx(x), h - 10);
    data.forEach((d, i) => {
      g.strokeStyle = COLORS[i % COLORS.length];
      g.fillStyle = COLORS[i % COLORS.length];
      g.lineWidth = 1.5;
      g.beginPath();
      d.forEach(([x, y], n) => (n ? g.lineTo(sx(x), sy(y)) : g.moveTo(sx(x), sy(y))));
      g.stroke();
      if (d.length <= 120) for (const [x, y] of d) g.fillRect(sx(x) - 2, sy(y) - 2, 4, 4);
    });
  }
}
