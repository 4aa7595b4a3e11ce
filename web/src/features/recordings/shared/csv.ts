// CSV exports: `signals` = every quantity of every computed frame (the filtered ones,
// e.g. distance_m, next to the raw ones, e.g. raw_distance_m), one column per float,
// named `<quantity>[<label>]` with the layout's sensor or pair names where they fit, else
// `<quantity>[<i>]`; `packets` = the raw stream, one notification per row (arrival time,
// link, bytes as hex).
import type { FrameLayout } from '../../live-capture/shared/pipeline-config';
import type { PackedRawRecords } from '../../live-capture/shared/raw-stream';

function columns(layout: FrameLayout): { name: string; offset: number }[] {
  const sensors = Array.isArray(layout.sensors) ? (layout.sensors as string[]) : [];
  const pairs = Array.isArray(layout.pairs) ? (layout.pairs as string[][]).map((p) => p.join('-')) : [];
  const fields = Object.entries(layout)
    .filter(([k, v]) => k !== 'stride' && ((Array.isArray(v) && typeof v[0] === 'number' && typeof v[1] === 'number') || (k === 'time_s' && typeof v === 'number')))
    .map(([k, v]) => [k, typeof v === 'number' ? [v, 1] : v] as [string, [number, number]])
    .sort((a, b) => a[1][0] - b[1][0]);
  const out: { name: string; offset: number }[] = [];
  for (const [name, [offset, length]] of fields) {
    if (length === 1) {
      out.push({ name, offset });
      continue;
    }
    const fits = (labels: string[]) => labels.length > 0 && length % labels.length === 0;
    const per = fits(pairs) ? { labels: pairs, n: length / pairs.length } : fits(sensors) ? { labels: sensors, n: length / sensors.length } : undefined;
    for (let i = 0; i < length; i++) {
      const label = per ? `${per.labels[Math.floor(i / per.n)]}${per.n > 1 ? `.${i % per.n}` : ''}` : String(i);
      out.push({ name: `${name}[${label}]`, offset: offset + i });
    }
  }
  return out;
}

const num = (v: number) => (Number.isNaN(v) ? '' : String(v));

export function signalsCsv(layout: FrameLayout, frames: Float32Array): string {
  const cols = columns(layout);
  const rows = [cols.map((c) => c.name).join(',')];
  const stride = layout.stride;
  for (let f = 0; f * stride < frames.length; f++) rows.push(cols.map((c) => num(frames[f * stride + c.offset]!)).join(','));
  return rows.join('\n') + '\n';
}

export function packetsCsv(raw: PackedRawRecords): string {
  const rows = ['time_s,link,length,bytes_hex'];
  let o = 0;
  for (let i = 0; i < raw.lengths.length; i++) {
    const n = raw.lengths[i]!;
    let hex = '';
    for (let k = o; k < o + n; k++) hex += raw.bytes[k]!.toString(16).padStart(2, '0');
    rows.push(`${(raw.timesUs[i]! / 1e6).toFixed(6)},${raw.links[i]},${n},${hex}`);
    o += n;
  }
  return rows.join('\n') + '\n';
}
