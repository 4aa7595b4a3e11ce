// The pose network in the worker: an exported streaming ONNX step (train/export.py) run
// by onnxruntime-web on each step's frames at once (the model is causal: any split of a
// stream into calls gives the same poses), its recurrent state fed back each call.
// No DOM. The caller passes the onnxruntime module in, so the worker entry decides how
// onnxruntime finds its wasm (served from this origin) and tests can use Node's build.
import type * as Ort from 'onnxruntime-web';
import { MODEL_INPUT, POSE } from '../../../generated/layout';
import { checkSidecar, type PoseModelSidecar } from '../shared/pose-layout';

export type OrtModule = typeof Ort;

/** The pose fields in output order, each filled from the ONNX output of its name. */
const POSE_FIELDS = Object.entries(POSE.fields);

export class PoseModel {
  readonly sidecar: PoseModelSidecar;
  readonly #ort: OrtModule;
  readonly #session: Ort.InferenceSession;
  #state: Record<string, Ort.Tensor> = {};

  private constructor(ort: OrtModule, session: Ort.InferenceSession, sidecar: PoseModelSidecar) {
    this.#ort = ort;
    this.#session = session;
    this.sidecar = sidecar;
    this.reset();
  }

  /** Loads `<base>.onnx` and its sidecar `<base>.json` (e.g. `models/uip`). */
  static async load(ort: OrtModule, baseUrl: string, fetchFn: typeof fetch = fetch): Promise<PoseModel> {
    const get = async (url: string) => {
      const r = await fetchFn(url);
      if (!r.ok) throw new Error(`pose model ${url}: HTTP ${r.status}`);
      return r;
    };
    const [sidecarJson, bytes] = await Promise.all([
      get(`${baseUrl}.json`).then((r) => r.json() as Promise<unknown>),
      get(`${baseUrl}.onnx`).then(async (r) => new Uint8Array(await r.arrayBuffer())),
    ]);
    const sidecar = checkSidecar(sidecarJson, `${baseUrl}.json`);
    return PoseModel.fromBytes(ort, bytes, sidecar);
  }

  static async fromBytes(ort: OrtModule, onnx: Uint8Array, sidecar: PoseModelSidecar): Promise<PoseModel> {
    const session = await ort.InferenceSession.create(onnx, { executionProviders: ['wasm'], graphOptimizationLevel: 'all' });
    const missing = [sidecar.input.name, ...sidecar.state.map((s) => s.name)].filter((n) => !session.inputNames.includes(n));
    if (missing.length) throw new Error(`pose model: the ONNX file lacks inputs ${missing.join(', ')}`);
    const noOutput = [...POSE_FIELDS.map(([name]) => name), ...sidecar.state.map((s) => s.output)].filter((n) => !session.outputNames.includes(n));
    if (noOutput.length) throw new Error(`pose model: the ONNX file lacks outputs ${noOutput.join(', ')}`);
    return new PoseModel(ort, session, sidecar);
  }

  /** Zero state: the start of a capture. */
  reset(): void {
    this.#state = Object.fromEntries(
      this.sidecar.state.map((s) => [s.name, new this.#ort.Tensor('float32', new Float32Array(s.shape.reduce((a, b) => a * b, 1)), s.shape)]),
    );
  }

  /**
   * Runs `n` consecutive frames (`inputs`: n × `MODEL_INPUT.stride` values, NaN = a
   * distance not measured) and writes one pose (`POSE` layout, the outputs as the model
   * gives them) per frame into `out`: frame k at `offset + k * stride`. Frames must come
   * in order, one per model frame (60 Hz).
   */
  async run(inputs: Float32Array, n: number, out: Float32Array, offset: number, stride: number): Promise<void> {
    if (n === 0) return;
    const input = new this.#ort.Tensor('float32', inputs.subarray(0, n * MODEL_INPUT.stride), [1, n, MODEL_INPUT.stride]);
    const result = await this.#session.run({ [this.sidecar.input.name]: input, ...this.#state });
    for (const s of this.sidecar.state) this.#state[s.name] = result[s.output]!;
    for (const [name, f] of POSE_FIELDS) {
      const data = result[name]!.data as Float32Array;
      for (let k = 0; k < n; k++) out.set(data.subarray(f.len * k, f.len * (k + 1)), offset + k * stride + f.offset);
    }
  }

  async release(): Promise<void> {
    await this.#session.release();
  }
}
