// The live view: the avatar (AvatarScene) posed by the newest pose frame the pipeline
// worker sent, drawn on every animation frame while a session runs. Counts its own
// frame rate for the debug panel and the browser bench.
import type { FramesEvent } from '../../live-capture/client/capture-session';
import { layoutRange } from '../../live-capture/shared/pipeline-config';
import { AvatarScene } from './avatar-scene';

export class LiveAvatar {
  readonly scene: AvatarScene;
  /** Pose frames shown so far (frames with a pose; NaN ones are held over). */
  poses = 0;
  /** Time of the newest pose received, s (session clock); NaN before the first. */
  poseTimeS = Number.NaN;
  /** Time of the pose the body shows now (last drawn), s (session clock). */
  drawnTimeS = Number.NaN;
  readonly #pose = new Float32Array(96 + 3);
  #havePose = false;
  /** A pose arrived since the last draw. */
  #fresh = false;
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

  /** Takes the newest frame of a batch that carries a pose; frames without one are ignored. */
  onFrames(e: FramesEvent): void {
    const rot = layoutRange(e.layout, 'pose_wxyz');
    const root = layoutRange(e.layout, 'root_m');
    const time = layoutRange(e.layout, 'time_s')?.[0] ?? (typeof e.layout.time_s === 'number' ? e.layout.time_s : 0);
    if (!rot || !root) return;
    for (let k = e.count - 1; k >= 0; k--) {
      const base = k * e.layout.stride;
      if (!Number.isFinite(e.frames[base + rot[0]]!) || !Number.isFinite(e.frames[base + root[0]]!)) continue;
      this.#pose.set(e.frames.subarray(base + rot[0], base + rot[0] + 96), 0);
      this.#pose.set(e.frames.subarray(base + root[0], base + root[0] + 3), 96);
      this.poseTimeS = e.frames[base + time]!;
      this.#havePose = true;
      this.#fresh = true;
      this.poses += 1;
      return;
    }
  }

  /** Draws on every animation frame until `stop`. */
  start(): void {
    if (this.#running) return;
    this.#running = true;
    // Draws on every animation frame, with the newest pose (poses come in bursts, one
    // per Bluetooth connection event, so a frame may have none new).
    const draw = (t: number) => {
      if (!this.#running) return;
      if (this.#fresh) {
        this.#fresh = false;
        this.scene.setPose(this.#pose, 0, this.#pose, 96);
        this.drawnTimeS = this.poseTimeS;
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
    this.#havePose = false;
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
