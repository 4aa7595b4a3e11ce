// Live plot (uPlot) of one quantity from the core's frames: per-node acceleration or
// angular-rate magnitude, or the 15 pair distances. The quantity is picked with a
// <select>, series are shown or hidden with checkboxes (keyboard reachable, unlike
// uPlot's legend). Keeps the last `windowS` seconds of every quantity, so switching shows
// history at once. Redraws at most every `redrawMs`.
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import { h, setText } from '../../../commons/dom';
import { t, type MessageKey } from '../../../i18n';
import { NODE_NAMES, NODE_PAIRS } from '../../../shared/protocol';
import { layoutRange, timeOffset, type FrameLayout } from '../../live-capture/shared/pipeline-config';
import type { FramesEvent } from '../../live-capture/client/capture-session';

export type Quantity = 'acceleration' | 'angular-rate' | 'distance';

/**
 * Where each quantity comes from, in order of preference: the first frame field the
 * core's layout has. `norm3`: magnitude of x, y, z per node; `quat-rate`: angular rate
 * from consecutive orientations (x, y, z, w per node); `scalar`: one value per series,
 * with `fallback` filling values the preferred field leaves NaN.
 */
interface Source {
  field: string;
  reduce: 'norm3' | 'quat-rate' | 'scalar';
  fallback?: string;
}
const QUANTITIES: Record<Quantity, { label: MessageKey; series: string[]; sources: Source[] }> = {
  // |a| per node, m/s²: gravity-free, world frame
  acceleration: {
    label: 'plot-acceleration',
    series: [...NODE_NAMES],
    sources: [{ field: 'acc_world_mps2', reduce: 'norm3' }],
  },
  // |ω| per node, rad/s: from the fused orientations
  'angular-rate': {
    label: 'plot-angular-rate',
    series: [...NODE_NAMES],
    sources: [{ field: 'ori_world_wxyz', reduce: 'quat-rate' }],
  },
  // per pair, m: filtered where the core has it, else the raw range
  distance: {
    label: 'plot-distance',
    series: NODE_PAIRS.map(([a, b]) => `${a}-${b}`),
    sources: [
      { field: 'distance_m', reduce: 'scalar', fallback: 'raw_distance_m' },
      { field: 'raw_distance_m', reduce: 'scalar' },
    ],
  },
};

function pickSource(layout: FrameLayout, q: Quantity): { source: Source; range: [number, number]; fallback?: [number, number] } | undefined {
  for (const source of QUANTITIES[q].sources) {
    const range = layoutRange(layout, source.field);
    if (range) return { source, range, fallback: source.fallback ? layoutRange(layout, source.fallback) : undefined };
  }
  return undefined;
}

/** Series colours, one per node (pairs reuse them in turn). */
const COLORS = ['#d62728', '#1f77b4', '#ff7f0e', '#2ca02c', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf'];

function seriesLabel(q: Quantity, key: string): string {
  if (q !== 'distance') return t(`node-${key}` as MessageKey);
  const [a, b] = NODE_PAIRS.find(([x, y]) => `${x}-${y}` === key)!;
  return `${t(`node-${a}` as MessageKey)} – ${t(`node-${b}` as MessageKey)}`;
}

/** Fixed-size ring of (time, values...) rows. */
class Ring {
  readonly t: Float64Array;
  readonly v: Float32Array[];
  #head = 0;
  #len = 0;
  constructor(readonly capacity: number, readonly series: number) {
    this.t = new Float64Array(capacity);
    this.v = Array.from({ length: series }, () => new Float32Array(capacity));
  }
  push(time: number, values: ArrayLike<number>) {
    this.t[this.#head] = time;
    for (let s = 0; s < this.series; s++) this.v[s]![this.#head] = values[s] ?? NaN;
    this.#head = (this.#head + 1) % this.capacity;
    this.#len = Math.min(this.#len + 1, this.capacity);
  }
  /** Oldest first, as uPlot's aligned data (NaN -> null: a gap). */
  aligned(): uPlot.AlignedData {
    const start = (this.#head - this.#len + this.capacity) % this.capacity;
    const idx = (k: number) => (start + k) % this.capacity;
    const ts = Array.from({ length: this.#len }, (_, k) => this.t[idx(k)]!);
    const vs = this.v.map((arr) =>
      Array.from({ length: this.#len }, (_, k) => {
        const x = arr[idx(k)]!;
        return Number.isFinite(x) ? x : null;
      }),
    );
    return [ts, ...vs];
  }
  get length() {
    return this.#len;
  }
  clear() {
    this.#head = 0;
    this.#len = 0;
  }
}

export interface SignalPlotOptions {
  /** Seconds of history kept. */
  windowS?: number;
  /** Frames per second expected (sizes the history). */
  rateHz?: number;
  /** Plot height, CSS pixels. */
  height?: number;
  /** Shortest time between redraws, ms. */
  redrawMs?: number;
}

export class SignalPlot {
  readonly el: HTMLElement;
  quantity: Quantity = 'acceleration';
  readonly #rings: Record<Quantity, Ring>;
  readonly #shown: Record<Quantity, boolean[]>;
  readonly #height: number;
  readonly #redrawMs: number;
  readonly #plotHost: HTMLDivElement;
  readonly #seriesBox: HTMLFieldSetElement;
  readonly #note: HTMLParagraphElement;
  readonly #select: HTMLSelectElement;
  #plot: uPlot | undefined;
  #layout: FrameLayout | undefined;
  #dirty = false;
  #lastDraw = 0;
  #raf = 0;
  #resize: ResizeObserver | undefined;
  #prevQuat: Float32Array | undefined;
  #prevQuatTime = 0;

  constructor(opts: SignalPlotOptions = {}) {
    const capacity = Math.round((opts.windowS ?? 10) * (opts.rateHz ?? 60));
    this.#height = opts.height ?? 220;
    this.#redrawMs = opts.redrawMs ?? 100;
    const qs = Object.keys(QUANTITIES) as Quantity[];
    this.#rings = Object.fromEntries(qs.map((q) => [q, new Ring(capacity, QUANTITIES[q].series.length)])) as Record<Quantity, Ring>;
    this.#shown = Object.fromEntries(qs.map((q) => [q, QUANTITIES[q].series.map(() => true)])) as Record<Quantity, boolean[]>;

    this.#select = h(
      'select',
      { id: 'plot-quantity', onchange: () => this.setQuantity(this.#select.value as Quantity) },
      ...qs.map((q) => h('option', { value: q }, t(QUANTITIES[q].label))),
    );
    this.#seriesBox = h('fieldset', { class: 'plot-series' });
    this.#note = h('p', { class: 'plot-note', hidden: true });
    this.#plotHost = h('div', { class: 'plot-host', role: 'img' });
    this.el = h(
      'section',
      { class: 'panel signal-plot', 'aria-labelledby': 'plot-heading' },
      h('h2', { id: 'plot-heading' }, t('plot-heading')),
      h('div', { class: 'plot-controls' }, h('label', { for: 'plot-quantity' }, t('plot-quantity')), this.#select, this.#seriesBox),
      this.#note,
      this.#plotHost,
    );
    this.#buildSeriesBox();
  }

  /** Call once the element is in the document (uPlot measures its container). */
  mount() {
    this.#resize = new ResizeObserver(() => this.#plot?.setSize({ width: this.#width(), height: this.#height }));
    this.#resize.observe(this.#plotHost);
    this.#rebuild();
  }

  setQuantity(q: Quantity) {
    this.quantity = q;
    this.#select.value = q;
    this.#buildSeriesBox();
    this.#rebuild();
  }

  /** Appends frames (any core: quantities its layout lacks are skipped). */
  push(ev: FramesEvent) {
    if (ev.layout !== this.#layout) {
      this.#layout = ev.layout;
      this.#prevQuat = undefined;
      this.#updateNote();
    }
    const { frames, count, layout } = ev;
    const t0 = timeOffset(layout);
    const values = new Float32Array(NODE_PAIRS.length);
    for (const q of Object.keys(QUANTITIES) as Quantity[]) {
      const picked = pickSource(layout, q);
      if (!picked) continue;
      const { source, range, fallback } = picked;
      const n = QUANTITIES[q].series.length;
      const ring = this.#rings[q];
      for (let k = 0; k < count; k++) {
        const base = k * layout.stride;
        const time = frames[base + t0]!;
        if (source.reduce === 'quat-rate') {
          if (!this.#quatRates(frames, base + range[0], time, values)) continue;
        } else {
          for (let s = 0; s < n; s++) {
            if (source.reduce === 'norm3') {
              const o = base + range[0] + 3 * s;
              values[s] = Math.hypot(frames[o]!, frames[o + 1]!, frames[o + 2]!);
            } else {
              const v = frames[base + range[0] + s]!;
              values[s] = Number.isFinite(v) || !fallback ? v : frames[base + fallback[0] + s]!;
            }
          }
        }
        ring.push(time, values);
      }
    }
    this.#dirty = true;
    this.#scheduleDraw();
  }

  /** |ω| per node from this frame's orientations and the previous frame's; false on the first. */
  #quatRates(frames: Float32Array, at: number, time: number, out: Float32Array): boolean {
    const cur = frames.subarray(at, at + 4 * NODE_NAMES.length);
    const prev = this.#prevQuat;
    const dt = time - this.#prevQuatTime;
    this.#prevQuat = Float32Array.from(cur);
    this.#prevQuatTime = time;
    if (!prev || !(dt > 0)) return false;
    for (let s = 0; s < NODE_NAMES.length; s++) {
      let dot = 0;
      for (let i = 0; i < 4; i++) dot += cur[4 * s + i]! * prev[4 * s + i]!;
      // Rotation angle between the two unit quaternions, over the frame interval.
      out[s] = (2 * Math.acos(Math.min(1, Math.abs(dot)))) / dt;
    }
    return true;
  }

  clear() {
    for (const r of Object.values(this.#rings)) r.clear();
    this.#plot?.setData(this.#rings[this.quantity].aligned());
  }

  dispose() {
    cancelAnimationFrame(this.#raf);
    this.#resize?.disconnect();
    this.#plot?.destroy();
    this.#plot = undefined;
  }

  /** Points currently held for the shown quantity (for tests and the empty state). */
  get points(): number {
    return this.#rings[this.quantity].length;
  }

  #width() {
    return Math.max(200, this.#plotHost.clientWidth || 600);
  }

  #buildSeriesBox() {
    const q = this.quantity;
    const spec = QUANTITIES[q];
    this.#seriesBox.replaceChildren(
      h('legend', {}, t('plot-series')),
      ...spec.series.map((key, i) => {
        const id = `plot-series-${key}`;
        const box = h('input', {
          type: 'checkbox',
          id,
          'data-series': key,
          onchange: () => {
            this.#shown[q][i] = box.checked;
            this.#plot?.setSeries(i + 1, { show: box.checked });
          },
        });
        box.checked = this.#shown[q][i]!;
        const label = h('label', { for: id }, box, seriesLabel(q, key));
        // Through the CSSOM, not a style attribute: the CSP allows no inline styles.
        label.style.setProperty('--series-color', COLORS[i % COLORS.length]!);
        return label;
      }),
    );
  }

  #updateNote() {
    const spec = QUANTITIES[this.quantity];
    const missing = this.#layout !== undefined && !pickSource(this.#layout, this.quantity);
    this.#note.hidden = !missing;
    setText(this.#note, missing ? t('plot-unavailable', { quantity: t(spec.label) }) : '');
  }

  #rebuild() {
    this.#plot?.destroy();
    const q = this.quantity;
    const spec = QUANTITIES[q];
    this.#updateNote();
    this.#plotHost.setAttribute('aria-label', t(spec.label));
    this.#plot = new uPlot(
      {
        width: this.#width(),
        height: this.#height,
        legend: { show: false },
        scales: { x: { time: false } },
        axes: [{ label: t('plot-time') }, { label: t(spec.label), size: 60 }],
        series: [
          { label: 't' },
          ...spec.series.map((key, i) => ({
            label: seriesLabel(q, key),
            stroke: COLORS[i % COLORS.length],
            width: 1.5,
            show: this.#shown[q][i],
            spanGaps: false,
          })),
        ],
      },
      this.#rings[q].aligned(),
      this.#plotHost,
    );
  }

  #scheduleDraw() {
    if (this.#raf) return;
    this.#raf = requestAnimationFrame(() => {
      this.#raf = 0;
      const now = performance.now();
      if (!this.#dirty) return;
      if (now - this.#lastDraw < this.#redrawMs) return this.#scheduleDraw();
      this.#dirty = false;
      this.#lastDraw = now;
      this.#plot?.setData(this.#rings[this.quantity].aligned());
    });
  }
}
