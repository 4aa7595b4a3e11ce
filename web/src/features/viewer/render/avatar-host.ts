// The live avatar's render loop, in the avatar worker: the scene drawn into the page's
// canvas through an OffscreenCanvas, posed by the pipeline worker's poses, which come
// straight from that worker through a MessagePort (no hop through the page). Drawing here keeps the page's main thread free: on software GL the browser
// reads every drawn frame back on the thread that drew it, and on the page that held the
// pipeline's answers in its queue (docs/results/performance.md).
//
// Poses arrive in bursts: a 60 Hz frame is due only once every node has sent samples past
// it, and nodes send their IMU samples in batches, so a step brings several frames at once
// (about 4 every 70 ms from the demo's gateway link). Showing only the newest of each burst
// would move the body at the burst rate; instead the frames queue and each animation frame
// shows the next one, skipping ahead when the queue grows past `MAX_BEHIND` frames (a slow
// renderer, a burst after a gap) so the body never falls more than that behind.
//
// The same host runs on the page where a browser has no OffscreenCanvas (client/live-avatar.ts):
// nothing here touches the DOM.
import { AvatarScene, type PointerSource, type Vec3 } from './avatar-scene';
import { POSE } from '../../../generated/layout';
import type { AvatarPoses, AvatarStatus, FromAvatar, ToAvatar } from '../shared/avatar-messages';
import { ElementProxy } from './element-proxy';

/** Frames the shown pose may lag the newest one before the queue skips ahead (100 ms at 60 Hz). */
const MAX_BEHIND = 6;
/** Queue bound while nothing draws (a hidden tab has no animation frames). */
const MAX_QUEUED = 120;
/** How often the page hears the loop's figures, ms (and at once on the first pose). */
const STATUS_EVERY_MS = 200;

type Post = (message: FromAvatar, transfer?: Transferable[]) => void;

/** A pose waiting to be shown: `POSE.stride` floats, its frame time, the pelvis rest it adds. */
interface QueuedPose {
  pose: Float32Array;
  timeS: number;
  pelvisRestM: readonly number[];
}

const nextFrame: (cb: (t: number) => void) => number =
  typeof requestAnimationFrame === 'function' ? (cb) => requestAnimationFrame(cb) : (cb) => setTimeout(() => cb(performance.now()), 16) as unknown as number;
const cancelFrame: (h: number) => void = typeof cancelAnimationFrame === 'function' ? cancelAnimationFrame : clearTimeout;

export class AvatarHost {
  #scene: AvatarScene | undefined;
  #proxy: ElementProxy | undefined;
  readonly #post: Post;
  /** Poses received and not shown yet, oldest first. */
  readonly #queue: QueuedPose[] = [];
  /** The pipeline worker's end of the pose channel. */
  #port: MessagePort | undefined;
  /** The world pelvis of the pose on show (root_pos_m + pelvis rest). */
  readonly #root = new Float32Array(POSE.fields.root_pos_m.len);
  #running = false;
  #raf = 0;
  #generation = 0;
  #poses = 0;
  #drawnTimeS = Number.NaN;
  /** Per frame drawn in the last second: its timestamp, and whether it showed a new pose. */
  readonly #draws: { t: number; fresh: boolean }[] = [];
  #lastStatusMs = -Infinity;
  #follow = true;

  constructor(post: Post) {
    this.#post = post;
  }

  /** `pointers`: where the scene's orbit controls listen; in the worker, a proxy fed by `pointer` messages. */
  async handle(msg: ToAvatar, pointers?: PointerSource): Promise<void> {
    switch (msg.type) {
      case 'init': {
        this.#proxy = pointers ? undefined : new ElementProxy();
        this.#proxy?.resize(msg.size);
        this.#scene = new AvatarScene(msg.canvas, pointers ?? (this.#proxy as unknown as PointerSource));
        this.#scene.followBody = this.#follow;
        this.#scene.setSize(msg.size.width, msg.size.height, msg.size.devicePixelRatio);
        try {
          await this.#scene.loadBody(msg.glbUrl);
          this.#post({ type: 'loaded', lite: this.#scene.lite });
        } catch (e) {
          this.#post({ type: 'failed', message: e instanceof Error ? e.message : String(e) });
        }
        break;
      }
      case 'resize':
        this.#proxy?.resize(msg.size);
        this.#scene?.setSize(msg.size.width, msg.size.height, msg.size.devicePixelRatio);
        break;
      case 'pointer':
        this.#proxy?.dispatchPointer(msg.event);
        break;
      case 'poses':
        this.#enqueue(msg);
        break;
      case 'port':
        this.#port?.close();
        this.#port = msg.port;
        this.#port.onmessage = (e: MessageEvent<AvatarPoses>) => {
          if (e.data?.type === 'poses') this.#enqueue(e.data);
        };
        break;
      case 'start':
        this.#start();
        break;
      case 'stop':
        this.#stop(msg.generation);
        break;
      case 'follow':
        this.#follow = msg.on;
        if (this.#scene) this.#scene.followBody = msg.on;
        break;
      case 'sample':
        this.#post({
          type: 'sample',
          id: msg.id,
          drawnTimeS: this.#drawnTimeS,
          joints: this.#scene?.joints() ?? [],
          camera: (this.#scene?.camera.position.toArray() ?? [0, 0, 0]) as Vec3,
        });
        break;
    }
  }

  #enqueue(msg: AvatarPoses): void {
    for (let k = 0; (k + 1) * POSE.stride <= msg.poses.length; k++) {
      this.#queue.push({ pose: msg.poses.subarray(k * POSE.stride, (k + 1) * POSE.stride), timeS: msg.timesS[k]!, pelvisRestM: msg.pelvisRestM });
    }
    if (this.#queue.length > MAX_QUEUED) this.#queue.splice(0, this.#queue.length - MAX_QUEUED);
  }

  #start(): void {
    if (this.#running) return;
    this.#running = true;
    const draw = (t: number) => {
      if (!this.#running) return;
      if (this.#queue.length > MAX_BEHIND) this.#queue.splice(0, this.#queue.length - MAX_BEHIND);
      const next = this.#queue.shift();
      const scene = this.#scene;
      if (next && scene && scene.bones.length > 0) {
        const root = POSE.fields.root_pos_m.offset;
        for (let k = 0; k < this.#root.length; k++) this.#root[k] = next.pose[root + k]! + (next.pelvisRestM[k] ?? 0);
        scene.setPose(next.pose, POSE.fields.pose_local_wxyz.offset, this.#root);
        this.#drawnTimeS = next.timeS;
        this.#poses += 1;
      }
      scene?.render();
      this.#draws.push({ t, fresh: next !== undefined });
      while (this.#draws.length > 0 && this.#draws[0]!.t < t - 1000) this.#draws.shift();
      if (t - this.#lastStatusMs >= STATUS_EVERY_MS || (next && this.#poses === 1)) this.#postStatus(t);
      this.#raf = nextFrame(draw);
    };
    this.#raf = nextFrame(draw);
  }

  #stop(generation: number): void {
    this.#running = false;
    cancelFrame(this.#raf);
    this.#generation = generation;
    this.#queue.length = 0;
    this.#poses = 0;
    this.#drawnTimeS = Number.NaN;
    this.#draws.length = 0;
    this.#scene?.setRestPose();
    this.#scene?.render();
    this.#postStatus(performance.now());
  }

  #postStatus(t: number): void {
    this.#lastStatusMs = t;
    const fresh = this.#draws.filter((d) => d.fresh).length;
    const status: AvatarStatus = {
      generation: this.#generation,
      poses: this.#poses,
      drawnTimeS: this.#drawnTimeS,
      fps: this.#draws.length,
      newPoseShare: this.#draws.length > 1 ? fresh / this.#draws.length : Number.NaN,
      lite: this.#scene?.lite ?? false,
    };
    this.#post({ type: 'status', ...status });
  }
}
