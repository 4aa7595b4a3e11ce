// The raw-stream codec for Node tests: the wasm core's reader and writer
// (`uip_proto::raw_stream`, the one implementation), called through the same worker-side
// functions the app's pipeline worker uses.
import { readFileSync } from 'node:fs';
import init, * as wasm from '../../web/src/wasm/pkg/uip_wasm.js';
import { packRecords, unpackRecords, type RawRecord } from '../../web/src/features/live-capture/shared/raw-stream';
import { encodeRawStreamWith, parseRawStreamWith } from '../../web/src/features/live-capture/worker/raw-stream-codec';

let ready: Promise<unknown> | undefined;

/** Initialises the wasm module (once) and returns `{parse, encode}` over records. */
export async function loadRawStreamCodec() {
  await (ready ??= init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) }));
  return {
    parse: (file: Uint8Array, allowTruncated = false): RawRecord[] => unpackRecords(parseRawStreamWith(wasm, file, allowTruncated)),
    encode: (records: readonly RawRecord[]): Uint8Array => encodeRawStreamWith(wasm, packRecords(records)),
  };
}
