// The pose network in the worker: an exported streaming ONNX step (train/export.py) run
// by onnxruntime-web, one frame at a time, its recurrent state fed back each frame.
// No DOM. The caller passes the onnxruntime module in, so the worker entry decides how
// onnxruntime finds its wasm (served from this origin) and tests can use Node's build.
import type * as Ort from 'onnxruntime-web';
import { checkSidecar, type PoseModelSidecar } from '../shared/pose-layout';

export type OrtModule = typeof Ort;

/** Floats one step writes: pose_wxyz (96), root_m (3), contact_prob (2). */
export const POSE_STEP_FLOATS = 96 + 3 + 2;

export class PoseModel {
  readonly sidecar: PoseModelSidecar;
  readonly #ort: OrtModule;
  readonly #session: Ort.InferenceSession;
  #state: Record<string, Ort.Tensor> = {};
  readonly #input: Float32Array;
  readonly #inputTensor: Ort.Tensor;

  private constructor(ort: OrtModule, session: Ort.InferenceSession, sidecar: PoseModelSidecar) {
    this.#ort = ort;
    this.#session = session;
    this.sidecar = sidecar;
    this.#input = new Float32Array(sidecar.input.shape[1]);
    this.#inputTensor = new ort.Tensor('float32', this.#input, sidecar.input.shape);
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
    return new PoseModel(ort, session, sidecar);
  }

  /** Zero state: the start of a capture. */
  reset(): void {
    this.#state = Object.fromEntries(
      this.sidecar.state.map((s) => [s.name, new this.#ort.Tensor('float32', new Float32Array(s.shape.reduce((a, b) => a * b, 1)), s.shape)]),
    );
  }

  /**
   * Runs one frame: `modelInput` (87 values, NaN = a distance not measured) in, and
   * POSE_STEP_FLOATS values written to `out` at `offset`. Frames must come in order,
   * one per model frame (60 Hz).
   */
  async step(modelInput: Float32Array, out: Float32Array, offset: number): Promise<void> {
    this.#input.set(modelInput);
    const result = await this.#session.run({ [this.sidecar.input.name]: this.#inputTensor, ...this.#state });
    for (const s of this.sidecar.state) this.#state[s.name] = result[s.output]!;
    out.set(result.pose_local_wxyz!.data as Float32Array, offset);
    const root = result.root_pos_m!.data as Float32Array;
    const rest = this.sidecar.pelvis_rest_m;
    out[offset + 96] = root[0]! + rest[0];
    out[offset + 97] = root[1]! + rest[1];
    out[offset + 98] = root[2]! + rest[2];
    out.set(result.contact_prob!.data as Float32Array, offset + 99);
  }

  async release(): Promise<void> {
    await this.#session.release();
  }
}
