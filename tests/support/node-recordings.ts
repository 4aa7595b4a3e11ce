// The app's recording reader, library and re-processing in Node, over the real wasm core
// (the worker API the browser's pipeline worker runs, called directly): what the
// hostile-input suite and the fuzz run drive.
import { readFileSync } from 'node:fs';
import init, * as wasm from '../../web/src/wasm/pkg/uip_wasm.js';
import { createPipelineApi } from '../../web/src/features/live-capture/worker/pipeline';
import { Library, type LoadedRecording } from '../../web/src/features/recordings/client/library';
import type { ReprocessBridge } from '../../web/src/features/recordings/client/reprocess';
import type { RecordingStore } from '../../web/src/features/recordings/client/recording-store';

let ready: Promise<{ memory: WebAssembly.Memory }> | undefined;

/** A bridge over a fresh worker API (no worker: the calls run here), `signal` honoured
 * between calls as the page's bridge does. */
function nodeBridge() {
  const api = createPipelineApi(async () => wasm);
  const live = (signal: AbortSignal) => signal.throwIfAborted();
  return {
    open: async (signal: AbortSignal, ...a: Parameters<typeof api.open>) => (live(signal), api.open(...a)),
    step: async (signal: AbortSignal, ...a: Parameters<typeof api.step>) => (live(signal), api.step(...a)),
    calibrate: async (signal: AbortSignal, ...a: Parameters<typeof api.calibrate>) => (live(signal), api.calibrate(...a)),
    parseRawStream: async (signal: AbortSignal, file: Uint8Array, allowTruncated = false, maxRecords?: number) => (live(signal), api.parseRawStream(file, allowTruncated, maxRecords)),
    encodeRawStream: async (signal: AbortSignal, ...a: Parameters<typeof api.encodeRawStream>) => (live(signal), api.encodeRawStream(...a)),
    terminate: () => api.close(),
  };
}

/** Loads the wasm core once; returns a library (file reading only: no IndexedDB in Node)
 * and a re-processing bridge factory. */
export async function nodeRecordings() {
  const exports = await (ready ??= init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) }));
  const library = new Library({} as RecordingStore, nodeBridge);
  return {
    library,
    wasm,
    /** Size of the wasm memory, bytes (it grows, never shrinks). */
    wasmMemoryBytes: () => exports.memory.buffer.byteLength,
    open: (bytes: Uint8Array): Promise<LoadedRecording> => library.open(bytes),
    reprocessBridge: (): ReprocessBridge => nodeBridge(),
  };
}
