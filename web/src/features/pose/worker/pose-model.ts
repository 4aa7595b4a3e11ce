// The pose network in the worker: an exported streaming ONNX step (train/export.py) run
// by onnxruntime-web on each step's frames at once (the model is causal: any split of a
// stream into calls gives the same poses), its recurrent state fed back each call.
// No DOM. The caller passes the onnxruntime module in, so the worker entry decides how
// onnxruntime finds its wasm (served from this origin) and tests can use Node's build.
import type * as Ort from 'onnxruntime-web';
import { checkSidecar, type PoseModelSidecar } from '../shared/pose-layout';

export type OrtModule = typeof Ort;

/** Floats one frame's pose takes: pose_wxyz (96), root_m (3), contact_prob (2). */
export const POSE_STEP_FLOATS = 96 + 3 + 2;
/** Model input values per frame. */
const INPUT_LEN = 87;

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
    return new PoseModel(ort, session, sidecar);
  }

  /** Zero state: the start of a capture. */
  reset(): void {
    this.#state = Object.fromEntries(
      this.sidecar.state.map((s) => [s.name, new this.#ort.Tensor('float32', new Float32Array(s.shape.reduce((a, b) => a * b, 1)), s.shape)]),
    );
  }

  /**
   * Runs `n` consecutive frames (`inputs`: n × 87 values, NaN = a distance not measured)
   * and writes POSE_STEP_FLOATS values per frame into `out`: frame k at
   * `offset + k * stride`. Frames must come in order, one per model frame (60 Hz).
   */
  async run(inputs: Float32Array, n: number, out: Float32Array, offset: number, stride: number): Promise<void> {
    if (n === 0) return;
    const input = new this.#ort.Tensor('float32', inputs.subarray(0, n * INPUT_LEN), [1, n, INPUT_LEN]);
    const result = await this.#session.run({ [this.sidecar.input.name]: input, ...this.#state });
    for (const s of this.sidecar.state) this.#state[s.name] = result[s.output]!;
    const pose = result.pose_local_wxyz!.data as Float32Array;
    const root = result.root_pos_m!.data as Float32Array;
    const contact = result.contact_prob!.data as Float32Array;
    const rest = this.sidecar.pelvis_rest_m;
    for (let k = 0; k < n; k++) {
      const at = offset + k * stride;
      out.set(pose.subarray(96 * k, 96 * k + 96), at);
      out[at + 96] = root[3 * k]! + rest[0];
      out[at + 97] = root[3 * k + 1]! + rest[1];
      out[at + 98] = root[3 * k + 2]! + rest[2];
      out[at + 99] = contact[2 * k]!;
      out[at + 100] = contact[2 * k + 1]!;
    }
  }

  async release(): Promise<void> {
    await this.#session.release();
  }
}
