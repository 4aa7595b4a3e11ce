// Entry of the pipeline worker: the wasm core, loaded lazily on the first `open`, and
// the pose model run by onnxruntime-web's wasm backend. Every file is served from this
// origin (no CDN): the core's wasm and onnxruntime's come through Vite as asset URLs.
import init, * as wasm from '../wasm/pkg/uip_wasm.js';
import wasmUrl from '../wasm/pkg/uip_wasm_bg.wasm?url';
import ortWasmUrl from 'onnxruntime-web/ort-wasm-simd-threaded.wasm?url';
import { createPipelineApi } from '../features/live-capture/worker/pipeline';
import { PoseModel } from '../features/pose/worker/pose-model';
import { expose } from './rpc';

const api = createPipelineApi(
  async () => {
    await init({ module_or_path: wasmUrl });
    return wasm;
  },
  async (baseUrl) => {
    const ort = await import('onnxruntime-web/wasm');
    ort.env.wasm.wasmPaths = { wasm: ortWasmUrl };
    // One thread: a batch-1 LSTM step is a chain of small matrix-vector products, which
    // threads only slow down with their hand-offs (docs/results/performance.md).
    ort.env.wasm.numThreads = 1;
    return PoseModel.load(ort, baseUrl);
  },
);

// The raw-stream codec is stateless, and the avatar's port touches no session: they need
// not wait for the session's calls.
expose(api, undefined, ['parseRawStream', 'encodeRawStream', 'attachAvatar']);
