// The core's raw-stream reader holds a file and its records, nothing more: reading a
// 64 MiB stream grows a fresh wasm memory by about twice the file (the copy of the file
// the call takes, plus the packed records), where a reader with a record object per
// notification and copying getters took four times. Wasm memory never shrinks, so this is
// what a big file costs a worker for good. (Its own test file: a fresh wasm instance.)
import { readFileSync } from 'node:fs';
import { expect, it } from 'vitest';
import init, * as wasm from '../../web/src/wasm/pkg/uip_wasm.js';
import { parseRawStreamWith } from '../../web/src/features/live-capture/worker/raw-stream-codec';
import { rawStream } from '../support/hostile-files.mjs';

it('reading a 64 MiB raw stream grows wasm memory by at most 2.3 times the file', async () => {
  const exports = await init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
  // 400-byte notifications, as a gateway sends: 164,886 of them.
  const file = rawStream(Math.floor((64 * 2 ** 20 - 8) / 407), 2000, 400);
  const before = exports.memory.buffer.byteLength;
  const records = parseRawStreamWith(wasm, file);
  const grown = exports.memory.buffer.byteLength - before;
  expect(records.lengths.length).toBe(164_886);
  expect(records.bytes.length).toBe(164_886 * 400);
  console.log(`raw stream of ${(file.length / 2 ** 20).toFixed(0)} MiB: wasm memory grew by ${(grown / 2 ** 20).toFixed(0)} MiB (${(grown / file.length).toFixed(2)}× the file)`);
  expect(grown).toBeLessThan(2.3 * file.length);
});
