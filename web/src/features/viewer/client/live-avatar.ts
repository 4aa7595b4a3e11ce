// The live view on the page: a canvas whose drawing runs in the avatar worker
// (render/avatar-host.ts, through an OffscreenCanvas), so that the page's main thread
// stays free for the pipeline's answers. Live poses go from the pipeline worker to the
// avatar's host directly, through the MessagePort `attachPipeline` hands over; this side
// forwards what the worker cannot see: the stage's size, pointer and wheel events for the
// orbit camera, and the poses of a recording replayed on the page; it keeps the loop's figures (poses shown, frame rate) for the debug panel,
// the tests and the bench. Where a browser has no OffscreenCanvas the same host draws on
// the page.
import type { FramesEvent } from '../../live-capture/client/capture-session';
import { packPoses, type AvatarSample, type FromAvatar, type PointerFields, type StageSize, type ToAvatar } from '../shared/avatar-messages';
import { AvatarHost } from '../render/avatar-host';

const FORWARDED = ['pointerdown', 'pointermove', 'pointerup', 'pointercancel', 'wheel', 'contextmenu'] as const;

export class LiveAvatar {
  /** Pose frames shown since the last start (from the render loop, a few times a second). */
  poses = 0;
  /** Time of the pose on show, s (session clock); NaN before the first. */
  drawnTimeS = Number.NaN;
  /** Frames drawn over the last second (the render loop's rate). */
  fps = 0;
  /** Share of the last second's drawn frames that showed a new pose, 0-1. */
  newPoseShare = Number.NaN;
  /** Software rendering (lite scene): known once the body has loaded. */
  lite = false;
  /** The render loop draws in a worker (false: on the page, no OffscreenCanvas here). */
  readonly offscreen: boolean;
  readonly #canvas: HTMLCanvasElement;
  readonly #send: (msg: ToAvatar, transfer?: Transferable[]) => void;
  #generation = 0;
  #nextSample = 1;
  readonly #samples = new Map<number, (s: AvatarSample) => void>();
  #loaded: { resolve(): void; reject(e: Error): void } | undefined;

  constructor(private readonly container: HTMLElement) {
    this.#canvas = document.createElement('canvas');
    this.#canvas.style.touchAction = 'none';
    container.appendChild(this.#canvas);
    this.offscreen = typeof this.#canvas.transferControlToOffscreen === 'function' && typeof Worker !== 'undefined';
    if (this.offscreen) {
      const worker = new Worker(new URL('../../../worker/avatar.worker.ts', import.meta.url), { type: 'module', name: 'avatar' });
      worker.addEventListener('message', (e: MessageEvent<FromAvatar>) => this.#receive(e.data));
      worker.addEventListener('error', (e: ErrorEvent) => {
        e.preventDefault();
        this.#receive({ type: 'failed', message: `avatar worker failed: ${e.message || 'could not start'}` });
      });
      this.#send = (msg, transfer = []) => worker.postMessage(msg, transfer);
      this.#forwardPointers();
    } else {
      const host = new AvatarHost((msg) => this.#receive(msg));
      this.#send = (msg) => void host.handle(msg, this.#canvas);
    }
    new ResizeObserver(() => this.#send({ type: 'resize', size: this.#size() })).observe(container);
  }

  /** Loads the body (public/avatar/body.glb) into the scene; resolves once it is on show. */
  load(glbUrl: string): Promise<void> {
    return new Promise((resolve, reject) => {
      this.#loaded = { resolve, reject };
      const canvas = this.offscreen ? this.#canvas.transferControlToOffscreen() : this.#canvas;
      this.#send({ type: 'init', canvas, glbUrl, size: this.#size() }, this.offscreen ? [canvas as OffscreenCanvas] : []);
    });
  }

  /** Keep the orbit target over the pelvis as the body moves. */
  set followBody(on: boolean) {
    this.#send({ type: 'follow', on });
  }

  /** From now on the host takes live poses from `port`, whose other end the pipeline
   * worker posts to (PipelineBridge.connectAvatar). */
  attachPipeline(port: MessagePort): void {
    this.#send({ type: 'port', port }, [port]);
  }

  /** Sends the frames of a batch that carry a pose to the render loop (a recording
   * replayed on the page; live poses come through the pipeline's port). */
  showFrames(e: FramesEvent): void {
    const msg = packPoses(e.layout, e.frames, e.count, e.pelvisRestM ?? [0, 0, 0]);
    if (msg) this.#send(msg, [msg.poses.buffer, msg.timesS.buffer]);
  }

  /** Draws on every animation frame until `stop`. */
  start(): void {
    this.#send({ type: 'start' });
  }

  /** Stops drawing and shows the rest pose. */
  stop(): void {
    this.#generation += 1;
    this.poses = 0;
    this.fps = 0;
    this.drawnTimeS = Number.NaN;
    this.newPoseShare = Number.NaN;
    this.#send({ type: 'stop', generation: this.#generation });
  }

  /** The joints on show (SMPL order, world metres), the time of their pose and the camera's position, read from the render loop. */
  sample(): Promise<AvatarSample> {
    const id = this.#nextSample++;
    return new Promise((resolve) => {
      this.#samples.set(id, resolve);
      this.#send({ type: 'sample', id });
    });
  }

  #receive(msg: FromAvatar): void {
    switch (msg.type) {
      case 'loaded':
        this.lite = msg.lite;
        this.#loaded?.resolve();
        break;
      case 'failed':
        this.#loaded?.reject(new Error(msg.message));
        break;
      case 'status':
        if (msg.generation !== this.#generation) return; // from before the last stop
        ({ poses: this.poses, drawnTimeS: this.drawnTimeS, fps: this.fps, newPoseShare: this.newPoseShare, lite: this.lite } = msg);
        break;
      case 'sample':
        this.#samples.get(msg.id)?.({ drawnTimeS: msg.drawnTimeS, joints: msg.joints, camera: msg.camera });
        this.#samples.delete(msg.id);
        break;
    }
  }

  #size(): StageSize {
    const r = this.container.getBoundingClientRect();
    return { width: this.container.clientWidth, height: this.container.clientHeight, left: r.left, top: r.top, devicePixelRatio: window.devicePixelRatio };
  }

  /** Pointer and wheel events on the canvas go to the worker's orbit controls. */
  #forwardPointers(): void {
    const c = this.#canvas;
    /** Pointers down on the canvas (two for a pinch): the controls listen to moves only while dragging. */
    const down = new Set<number>();
    for (const type of FORWARDED) {
      c.addEventListener(
        type,
        (e) => {
          const p = e as PointerEvent & WheelEvent;
          if (type === 'wheel' || type === 'contextmenu') e.preventDefault();
          if (type === 'pointerdown') {
            c.setPointerCapture(p.pointerId);
            down.add(p.pointerId);
          }
          if (type === 'pointermove' && !down.has(p.pointerId)) return;
          if (type === 'pointerup' || type === 'pointercancel') down.delete(p.pointerId);
          // Refresh the offset the controls use for zoom-to-cursor (the page may have scrolled).
          if (type === 'pointerdown' || type === 'wheel') this.#send({ type: 'resize', size: this.#size() });
          const event: PointerFields = {
            type,
            pointerId: p.pointerId ?? 0,
            pointerType: p.pointerType ?? 'mouse',
            button: p.button ?? 0,
            clientX: p.clientX,
            clientY: p.clientY,
            pageX: p.pageX,
            pageY: p.pageY,
            deltaX: p.deltaX ?? 0,
            deltaY: p.deltaY ?? 0,
            deltaMode: p.deltaMode ?? 0,
            ctrlKey: p.ctrlKey,
            metaKey: p.metaKey,
            shiftKey: p.shiftKey,
          };
          this.#send({ type: 'pointer', event });
        },
        { passive: type !== 'wheel' && type !== 'contextmenu' },
      );
    }
  }
}
