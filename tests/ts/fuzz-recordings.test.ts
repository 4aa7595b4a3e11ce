// Fuzzing `.uiprec` files through the real reader (`Library.open`: the zip and manifest
// checks, the core's raw-stream reader) and re-processing (the wasm pipeline): mutated
// manifests (any field set to a hostile value, removed, or joined by an unknown one;
// calibration, restarts and config filled with junk) and mutated entries (bit flips,
// cuts, gaps, lengths, NaN frames), with the checksums and counts recomputed in half the
// cases so a mutation reaches past them. Every case must end within 2 s, accepted or
// refused with a typed error (`RecordingFileError`, `RawStreamError`); one over 2 s is run
// again at the end, and fails only if it is over 2 s again (a shared machine stalls).
//
// `npm test` runs 2,000 cases. For a longer run (docs/results/hostile-inputs.md):
//   UIP_FUZZ_CASES=100000 UIP_FUZZ_SEED=1 UIP_FUZZ_REPORT=fuzz.json npx vitest run tests/ts/fuzz-recordings.test.ts
// Seeds 1, 2, 3, ... give disjoint cases (case i of seed s is seed s × 1,000,003 + i), so
// shards run side by side on several cores; UIP_FUZZ_FROM=i UIP_FUZZ_CASES=1 replays one.
import { writeFileSync } from 'node:fs';
import { crc32 } from 'node:zlib';
import { beforeAll, expect, it } from 'vitest';
import { reprocess } from '../../web/src/features/recordings/client/reprocess';
import { RecordingFileError, RecordingLimitError } from '../../web/src/features/recordings/shared/recording-file';
import { fixtureParts, zip, type RecordingParts } from '../support/hostile-files.mjs';
import { nodeRecordings } from '../support/node-recordings';

const CASES = Number(process.env.UIP_FUZZ_CASES ?? 2000);
const SEED = Number(process.env.UIP_FUZZ_SEED ?? 1);
/** First case (to replay one: its index, and UIP_FUZZ_CASES=1). */
const FROM = Number(process.env.UIP_FUZZ_FROM ?? 0);
const CASE_LIMIT_MS = 2000;
const NOTIFICATIONS = 60;

/** mulberry32: a small seeded generator, so a failing case can be replayed by its seed. */
function rng(seed: number) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

let env: Awaited<ReturnType<typeof nodeRecordings>>;
let base: RecordingParts;
beforeAll(async () => {
  env = await nodeRecordings();
  // The fixture's first 60 notifications (1.2 s) and 12 frames: every case is quick.
  const p = fixtureParts();
  let at = 8;
  for (let i = 0; i < NOTIFICATIONS; i++) at += 7 + (p.raw[at + 5]! | (p.raw[at + 6]! << 8));
  p.raw = p.raw.slice(0, at);
  p.manifest.raw.notifications = NOTIFICATIONS;
  p.manifest.duration_s = 1.3;
  p.frames = p.frames.slice(0, 12 * 4 * p.manifest.frames.stride);
  p.manifest.frames.count = 12;
  base = p;
});

const HOSTILE = [null, true, false, 0, -1, 1, 0.5, 60, 1e5, -1e9, 1e308, -0, 2 ** 32, 2 ** 53 + 2, '', 'x', '60', 'a'.repeat(5000), [], [1, 2], [0, 1e9], {}, { a: 1 }];

function mutateManifest(m: Record<string, unknown>, r: () => number): void {
  const pick = <T>(xs: readonly T[]): T => xs[Math.floor(r() * xs.length)]!;
  const kind = r();
  if (kind < 0.15) {
    // Calibration steps of every shape.
    m.calibration = Array.from({ length: 1 + Math.floor(r() * 4) }, () => {
      const c: Record<string, unknown> = { step: pick(['still', 'tpose', 'heading', 'jump', 1]), start_ms: r() * 3000, end_ms: r() * 3000, ok: r() < 0.5 };
      if (r() < 0.5) c[pick(['step', 'start_ms', 'end_ms', 'ok', 'reason'])] = pick(HOSTILE);
      if (r() < 0.2) delete c[pick(['step', 'start_ms', 'end_ms', 'ok'])];
      return c;
    });
    return;
  }
  if (kind < 0.25) {
    m.restarts_us = Array.from({ length: Math.floor(r() * 4) }, () => (r() < 0.8 ? r() * 3e6 : pick(HOSTILE)));
    return;
  }
  if (kind < 0.35) {
    const c = (m.pipeline_config = { ...(m.pipeline_config as object) }) as Record<string, unknown>;
    c[pick(['model_rate_hz', 'body_height_m', 'max_wait_ms', 'imu_rate_hz'])] = r() < 0.5 ? r() * 300 : pick(HOSTILE);
    return;
  }
  // Any field, at any depth: set to a hostile value, removed, or an unknown one added.
  const paths: [Record<string, unknown>, string][] = [];
  const walk = (o: unknown, depth: number) => {
    if (typeof o !== 'object' || o === null || depth > 3) return;
    for (const k of Object.keys(o)) {
      paths.push([o as Record<string, unknown>, k]);
      walk((o as Record<string, unknown>)[k], depth + 1);
    }
  };
  walk(m, 0);
  const [obj, key] = pick(paths);
  const how = r();
  if (how < 0.7) obj[key] = pick(HOSTILE);
  else if (how < 0.9) delete obj[key];
  else obj[`extra_${Math.floor(r() * 10)}`] = pick(HOSTILE);
}

function mutateBytes(bytes: Uint8Array, r: () => number, what: 'raw' | 'frames' | 'zip'): Uint8Array {
  const raw = what === 'raw';
  const out = bytes.slice();
  const kind = r();
  if (kind < 0.4) {
    for (let k = 1 + Math.floor(r() * 8); k > 0; k--) out[Math.floor(r() * out.length)]! ^= 1 << Math.floor(r() * 8);
    return out;
  }
  if (kind < 0.55) return out.slice(0, Math.floor(r() * out.length));
  if (raw && kind < 0.85) {
    // A record header's time, link or length.
    let at = 8;
    const target = Math.floor(r() * NOTIFICATIONS);
    for (let i = 0; i < target && at + 7 < out.length; i++) at += 7 + (out[at + 5]! | (out[at + 6]! << 8));
    if (at + 7 >= out.length) return out;
    const field = r();
    const view = new DataView(out.buffer);
    if (field < 0.5) view.setUint32(at, r() < 0.5 ? 0xffffffff : Math.floor(r() * 2 ** 32), true);
    else if (field < 0.7) out[at + 4] = Math.floor(r() * 256);
    else view.setUint16(at + 5, Math.floor(r() * 65536), true);
    return out;
  }
  if (what === 'frames') {
    // NaN or infinity into frames (time included).
    const f = new Float32Array(out.buffer);
    for (let k = 1 + Math.floor(r() * 4); k > 0; k--) f[Math.floor(r() * f.length)] = r() < 0.5 ? NaN : Infinity;
  }
  return out;
}

/** One fuzzed file: the seed decides everything. */
function fuzzCase(seed: number): Uint8Array {
  const r = rng(seed);
  const m = structuredClone(base.manifest);
  let raw = base.raw;
  let frames = base.frames;
  const what = r();
  if (what < 0.5) mutateManifest(m, r);
  else if (what < 0.75) raw = mutateBytes(raw, r, 'raw');
  else if (what < 0.9) frames = mutateBytes(frames, r, 'frames');
  else {
    mutateManifest(m, r);
    raw = mutateBytes(raw, r, 'raw');
  }
  if (r() < 0.5 && typeof m.raw === 'object' && m.raw && typeof m.frames === 'object' && m.frames) {
    // Counts and checksums made to match, so the mutation reaches the checks behind them.
    m.raw.crc32 = crc32(raw);
    m.frames.crc32 = crc32(frames);
  }
  // Entries deflated or stored, as a zip writer may choose.
  const method = r() < 0.5 ? 8 : 0;
  const file = zip([
    { name: 'manifest.json', data: Buffer.from(JSON.stringify(m) ?? 'null'), method },
    { name: 'raw.uipraw', data: raw, method },
    { name: 'frames.f32', data: frames, method },
  ]);
  // The container itself, now and then.
  if (r() < 0.05) return mutateBytes(file, r, 'zip');
  return file;
}

const typed = (e: unknown) => e instanceof RecordingFileError || (e instanceof Error && e.name === 'RawStreamError');

it(`${CASES} fuzzed recordings: each read and re-processed or refused with a typed error within ${CASE_LIMIT_MS} ms`, async () => {
  const untyped: string[] = [];
  const slow: string[] = [];
  const retried: string[] = [];
  const refusals = new Map<string, number>();
  let accepted = 0;
  let worstMs = 0;
  let totalMs = 0;
  const t0 = performance.now();
  const summary = (done: number) => ({
    cases: done,
    seed: SEED,
    accepted,
    refused: done - accepted,
    refusals: Object.fromEntries([...refusals].sort((a, b) => b[1] - a[1])),
    untyped: untyped.length,
    over_limit: slow.length,
    /** Over the limit on the first run only. */
    stalls: retried.length,
    worst_ms: Math.round(worstMs),
    mean_ms: +(totalMs / Math.max(done, 1)).toFixed(2),
    wall_s: Math.round((performance.now() - t0) / 1000),
  });
  // A long run leaves its figures so far behind it every 2,000 cases.
  const save = (done: number) =>
    process.env.UIP_FUZZ_REPORT &&
    writeFileSync(process.env.UIP_FUZZ_REPORT, JSON.stringify({ ...summary(done), finished: done === CASES, untyped_cases: untyped.slice(0, 50), slow_cases: slow.slice(0, 50), stalled_cases: retried.slice(0, 50) }, null, 1));
  /** Runs one case; answers its wall time, ms, and what ended it. */
  const run = async (seed: number): Promise<{ ms: number; error?: unknown }> => {
    const file = fuzzCase(seed);
    const start = performance.now();
    try {
      const rec = await env.open(file);
      await reprocess(rec, env.reprocessBridge());
      return { ms: performance.now() - start };
    } catch (error) {
      return { ms: performance.now() - start, error };
    }
  };
  /** Cases over the limit on the first run (the shared machine stalls now and then);
   * each is run again at the end and counts as slow only if it is slow again. */
  const stalled: number[] = [];
  for (let i = 0; i < CASES; i++) {
    if (i > 0 && i % 2000 === 0) save(i);
    const seed = SEED * 1_000_003 + FROM + i;
    const { ms, error: e } = await run(seed);
    if (e === undefined) accepted++;
    else {
      if (!typed(e)) untyped.push(`seed ${seed}: ${e instanceof Error ? `${e.name}: ${e.message}` : String(e)}`);
      const key = e instanceof RecordingLimitError ? `limit ${e.limit}` : e instanceof RecordingFileError ? `file ${e.part.split(':')[0]}` : e instanceof Error ? e.name : 'other';
      refusals.set(key, (refusals.get(key) ?? 0) + 1);
    }
    totalMs += ms;
    worstMs = Math.max(worstMs, ms);
    if (ms > CASE_LIMIT_MS) stalled.push(seed);
  }
  for (const seed of stalled) {
    const again = (await run(seed)).ms;
    if (again > CASE_LIMIT_MS) slow.push(`seed ${seed}: ${again.toFixed(0)} ms`);
    else retried.push(`seed ${seed}: ${again.toFixed(0)} ms on the second run`);
  }
  const report = summary(CASES);
  console.log(`recording fuzz: ${JSON.stringify(report)}`);
  save(CASES);
  expect(untyped.slice(0, 10)).toEqual([]);
  expect(slow.slice(0, 10)).toEqual([]);
  // The run reached past the checksums into the core: some files were read and re-processed.
  expect(accepted).toBeGreaterThan(CASES * 0.05);
}, 86_400_000);
