// Chart figures on uPlot (vendored into www/vendor by scripts/build-web). This module only
// adds what every figure of the page shares: a fixed-height box (so nothing shifts when a
// plot appears), a placeholder until there is data, axis labels with units, a live hover
// readout in the legend, resizing with the box, shared cursor and zoom for figures with a
// sync key, and a PNG download. uPlot itself handles drawing and devicePixelRatio.
import uPlot from "./vendor/uPlot.esm.js";
import { downloadBlob, h } from "./dom.js";
import { fmt } from "./format.js";

export const ALLOC_COLORS = { baseline: "#6b7280", equal: "#1d4ed8", expert: "#c2410c" };
export const RUN_COLORS = ["#0f766e", "#7c3aed", "#a16207", "#be185d", "#4d7c0f", "#1d4ed8", "#c2410c"];
/** Colours of the independent restarts of one search (restart 1, 2, 3, …). */
export const RESTART_COLORS = ["#1d4ed8", "#c2410c", "#0f766e", "#7c3aed", "#a16207", "#be185d", "#4d7c0f", "#475569"];

/** Plot heights (px) by size name; style.css reserves the same heights plus legend lines. */
const PLOT_HEIGHT = { sm: 170, md: 220, lg: 260 };

/** Charts sharing a sync key also share their x range: zooming one zooms all. */
const zoomGroups = new Map();

// Axis width from the longest tick label, so large or small numbers are never clipped.
function axisSize(self, values, axisIdx, cycleNum) {
  const axis = self.axes[axisIdx];
  if (cycleNum > 1) return axis._size;
  let size = axis.ticks.size + axis.gap;
  const longest = (values ?? []).reduce((a, v) => (v.length > a.length ? v : a), "");
  if (longest !== "") {
    self.ctx.font = axis.font[0];
    size += self.ctx.measureText(longest).width / devicePixelRatio;
  }
  return Math.ceil(size);
}

/** An x axis and a y axis with labels (units in the labels). */
export function axes(xLabel, yLabel) {
  return [
    { label: xLabel, size: axisSize },
    { label: yLabel, size: axisSize },
  ];
}

/** A data series with a hover readout that carries its unit. */
export function line(label, stroke, unit = "", extra = {}) {
  return {
    label,
    stroke,
    width: 1.5,
    spanGaps: false,
    value: (u, v) => (v == null ? "–" : `${fmt(v)}${unit ? ` ${unit}` : ""}`),
    ...extra,
  };
}

/**
 * Series options for a time history (a thousand points and more per line): one-pixel lines.
 * The canvas draws those as hairlines; a 1.5 px line of 1 500 points took 15–26 ms of the main
 * thread to rasterise per chart (Chromium's software canvas, measured in a trace), long enough
 * to block the page while the workers hold every core.
 */
export const HISTORY = { width: 1 };

/** The x series (the legend's first entry shows the x under the cursor). */
export function xSeries(label, unit = "") {
  return { label, value: (u, v) => (v == null ? "–" : `${fmt(v)}${unit ? ` ${unit}` : ""}`) };
}

/**
 * uPlot paths for grouped bars: `count` series side by side at each x, series `k` taking the
 * k-th share of 78 % of the slot (x values one apart).
 */
export function groupedBars(k, count) {
  const width = 0.78 / count;
  return uPlot.paths.bars({
    size: [1, Infinity],
    disp: {
      x0: { unit: 3, values: (u) => u.data[0].map((x) => x - (count / 2) * width + k * width) },
      size: { unit: 3, values: () => [width * 0.95] },
    },
  });
}

export class Chart {
  #u = null;
  #key = null;
  #lastWidth = 0;
  /** The box's width as the ResizeObserver last saw it (0: not yet laid out, or hidden). */
  #boxWidth = 0;
  #colors = [];

  /**
   * @param {HTMLElement} parent
   * @param {{title: string, description: string, size?: "sm"|"md"|"lg", legendLines?: 1|2|3,
   *   fileName: string, sync?: string, onDemand?: boolean}} opts  `onDemand`: drawn when the
   *   user asks (a button), not by the study; its figure carries `data-on-demand`.
   */
  constructor(parent, { title, description, size = "md", legendLines = 1, fileName, sync = null, onDemand = false }) {
    this.title = title;
    this.fileName = fileName;
    this.sync = sync;
    this.height = PLOT_HEIGHT[size];
    this.placeholder = h("p", { class: "placeholder" }, "Appears when the study reaches this stage.");
    this.body = h("div", { class: `chart-body h-${size} legend-${legendLines}`, role: "img", "aria-label": description }, this.placeholder);
    this.pngButton = h(
      "button",
      { type: "button", class: "small png", disabled: true, "aria-label": `Download “${title}” as PNG`, onclick: () => this.downloadPng() },
      "PNG",
    );
    this.figure = h("figure", { class: "chart", "data-on-demand": onDemand ? "" : null }, h("div", { class: "chart-head" }, h("figcaption", {}, title), this.pngButton), this.body);
    parent.append(this.figure);
    // The box's width comes from the observer, which reads it after the browser's own layout:
    // asking for clientWidth while a study streams results in would force a layout of the
    // whole page inside the task that draws the chart (measured: about half of that task).
    new ResizeObserver((entries) => {
      const w = Math.round(entries[entries.length - 1].contentRect.width);
      this.#boxWidth = w;
      if (this.#u && w > 0 && Math.abs(w - this.#lastWidth) >= 1) {
        this.#lastWidth = w;
        this.#u.setSize({ width: w, height: this.height });
      }
    }).observe(this.body);
  }

  get plot() {
    return this.#u;
  }

  /**
   * Draws `data` with uPlot `options` (series, axes, scales, hooks...). When `key` matches
   * the previous call, only the data changes; otherwise the plot is rebuilt.
   */
  draw(key, options, data) {
    if (this.#u && key === this.#key) {
      this.#u.setData(data);
      return;
    }
    this.#destroyPlot();
    this.#key = key;
    this.#colors = options.series.map((x) => (typeof x.stroke === "string" ? x.stroke : "#333"));
    this.placeholder.hidden = true;
    // Before the first observation (a chart drawn in the task that built it) the width is read.
    const width = this.#boxWidth || this.body.clientWidth || 600;
    const hooks = { ...(options.hooks ?? {}) };
    // The x range the chart shows, on its figure (`data-x-range="min max"`): what a zoom changed.
    hooks.setScale = [...(hooks.setScale ?? []), (u, scale) => scale === "x" && this.#publishRange(u)];
    if (this.sync) hooks.setScale.push((u, scale) => this.#shareZoom(u, scale));
    this.#u = new uPlot(
      {
        width,
        height: this.height,
        legend: { live: true },
        cursor: {
          drag: { x: true, y: false, setScale: true },
          sync: this.sync ? { key: this.sync } : undefined,
        },
        ...options,
        scales: { x: { time: false }, ...(options.scales ?? {}) },
        hooks,
      },
      data,
      // Built and drawn at once (`batch`) while still off the page, then attached: a canvas on
      // the page makes every font it sets bring the whole page's style up to date first, so
      // drawing there, while a study streams results in, forced that work into this task.
      (u, init) => u.batch(init),
    );
    this.body.append(this.#u.root);
    this.#lastWidth = width;
    this.#publishRange(this.#u);
    if (this.sync) {
      if (!zoomGroups.has(this.sync)) zoomGroups.set(this.sync, new Set());
      zoomGroups.get(this.sync).add(this);
    }
    this.pngButton.disabled = false;
  }

  /** Back to the placeholder (a new run starts). */
  clear(text = "Appears when the study reaches this stage.") {
    this.#destroyPlot();
    this.placeholder.textContent = text;
    this.placeholder.hidden = false;
    this.pngButton.disabled = true;
  }

  #destroyPlot() {
    zoomGroups.get(this.sync)?.delete(this);
    this.#u?.destroy();
    this.#u = null;
    this.#key = null;
  }

  #publishRange(u) {
    this.figure.dataset.xRange = `${u.scales.x.min} ${u.scales.x.max}`;
  }

  #sharing = false;

  #shareZoom(u, scale) {
    if (scale !== "x" || this.#sharing) return;
    const { min, max } = u.scales.x;
    for (const other of zoomGroups.get(this.sync) ?? []) {
      if (other === this || !other.#u) continue;
      const o = other.#u.scales.x;
      if (o.min === min && o.max === max) continue;
      other.#sharing = true;
      try {
        other.#u.setScale("x", { min, max });
      } finally {
        other.#sharing = false;
      }
    }
  }

  /** A PNG of the plot with its title and a legend, on white, at the screen's pixel ratio. */
  downloadPng() {
    const u = this.#u;
    if (!u) return;
    const src = u.ctx.canvas;
    const r = src.width / u.width || 1;
    const pad = Math.round(8 * r);
    const titleH = Math.round(24 * r);
    const legendH = Math.round(22 * r);
    const c = document.createElement("canvas");
    c.width = src.width + 2 * pad;
    c.height = src.height + titleH + legendH + 2 * pad;
    const ctx = c.getContext("2d");
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, c.width, c.height);
    ctx.fillStyle = "#111";
    ctx.font = `bold ${Math.round(14 * r)}px system-ui, sans-serif`;
    ctx.textBaseline = "middle";
    ctx.fillText(this.title, pad, pad + titleH / 2);
    ctx.drawImage(src, pad, pad + titleH);
    ctx.font = `${Math.round(12 * r)}px system-ui, sans-serif`;
    let x = pad;
    const y = pad + titleH + src.height + legendH / 2;
    u.series.forEach((s, i) => {
      if (i === 0 || !s.show) return;
      ctx.fillStyle = this.#colors[i] ?? "#333";
      ctx.fillRect(x, y - 5 * r, 14 * r, 10 * r);
      ctx.fillStyle = "#111";
      ctx.fillText(String(s.label), x + 18 * r, y);
      x += 18 * r + ctx.measureText(String(s.label)).width + 16 * r;
    });
    c.toBlob((blob) => {
      if (blob) downloadBlob(blob, `${this.fileName}.png`);
    }, "image/png");
  }
}
