// The live view: the avatar (AvatarScene) posed by the pipeline worker's pose frames,
// drawn on every animation frame while a session runs. Counts its own frame rate for the
// debug panel and the browser bench.
//
// Poses arrive in bursts: a 60 Hz frame is due only once every node has sent samples past
// it, and nodes send their IMU samples in batches, so a step brings several frames at once
// (about 4 every 70 ms from the demo's gateway link). Showing only the newest of each burst
// would move the body at the burst rate; instead the frames queue and each animation frame
// shows the next one, skipping ahead when the queue grows past `MAX_BEHIND` frames (a slow
// renderer, a burst after a gap) so the body never falls more than that behind.
import type { FramesEvent } from '../../live-capture/client/capture-session';
import { layoutRange } from '../../live-capture/shared/pipeline-config';
import { AvatarScene } from './avatar-scene';

/** Frames the shown pose may lag the newest one before the queue skips ahead (100 ms at 60 Hz). */
const MAX_BEHIND = 6;
/** Queue bound while nothing draws (a hidden tab has no animation frames). */
const MAX_QUEUED = 120;
const POSE_LEN = 96 + 3;

export class LiveAvatar {
  readonly scene: AvatarScene;
  /** Pose frames shown so far. */
  poses = 0;
  /** Time of the newest pose received, s (session clock); NaN before the first. */
  poseTimeS = Number.NaN;
  /** Time of the pose the body shows now (last drawn), s (session clock). */
  drawnTimeS = Number.NaN;
  /** Pose frames received and not shown yet, oldest first: 96 rotation + 3 root values and the time. */
  readonly #queue: { pose: Float32Array; timeS: number }[] = [];
  /** Spent queue entries, reused. */
  readonly #spare: Float32Array[] = [];
  #raf = 0;
  #running = false;
  /** Animation-frame timestamps of the last second, for the frame rate. */
  readonly #drawTimes: number[] = [];

  constructor(container: HTMLElement) {
    this.scene = new AvatarScene(container);
  }

  load(glbUrl: string): Promise<void> {
    return this.scene.loadBody(glbUrl);
  }

  /** Queues every frame of a batch that carries a pose; frames without one are skipped. */
  onFrames(e: FramesEvent): void {
    const rot = layoutRange(e.layout, 'pose_wxyz');
    const root = layoutRange(e.layout, 'root_m');
    const time = layoutRange(e.layout, 'time_s')?.[0] ?? (typeof e.layout.time_s === 'number' ? e.layout.time_s : 0);
    if (!rot || !root) return;
    for (let k = 0; k < e.count; k++) {
      const base = k * e.layout.stride;
      if (!Number.isFinite(e.frames[base + rot[0]]!) || !Number.isFinite(e.frames[base + root[0]]!)) continue;
      const pose = this.#spare.pop() ?? new Float32Array(POSE_LEN);
      pose.set(e.frames.subarray(base + rot[0], base + rot[0] + 96), 0);
      pose.set(e.frames.subarray(base + root[0], base + root[0] + 3), 96);
      this.poseTimeS = e.frames[base + time]!;
      this.#queue.push({ pose, timeS: this.poseTimeS });
    }
    while (this.#queue.length > MAX_QUEUED) this.#spare.push(this.#queue.shift()!.pose);
  }

  /** Pose frames waiting to be shown. */
  get queued(): number {
    return this.#queue.length;
  }

  /** Draws on every animation frame until `stop`. */
  start(): void {
    if (this.#running) return;
    this.#running = true;
    const draw = (t: number) => {
      if (!this.#running) return;
      while (this.#queue.length > MAX_BEHIND) this.#spare.push(this.#queue.shift()!.pose);
      const next = this.#queue.shift();
      if (next) {
        this.scene.setPose(next.pose, 0, next.pose, 96);
        this.drawnTimeS = next.timeS;
        this.poses += 1;
        this.#spare.push(next.pose);
      }
      this.scene.render();
      this.#drawTimes.push(t);
      while (this.#drawTimes.length > 0 && this.#drawTimes[0]! < t - 1000) this.#drawTimes.shift();
      this.#raf = requestAnimationFrame(draw);
    };
    this.#raf = requestAnimationFrame(draw);
  }

  /** Stops drawing and shows the rest pose. */
  stop(): void {
    this.#running = false;
    cancelAnimationFrame(this.#raf);
    for (const q of this.#queue.splice(0)) this.#spare.push(q.pose);
    this.poses = 0;
    this.drawnTimeS = this.poseTimeS = Number.NaN;
    this.#drawTimes.length = 0;
    this.scene.setRestPose();
    this.scene.render();
  }

  /** Frames drawn over the last second (the render loop's rate). */
  get fps(): number {
    return this.#drawTimes.length;
  }
}
