// Plays a mocap clip (public/viewer/*.json, train/viewer_export.py) on the avatar
// (AvatarScene: public/avatar/body.glb over a ground grid, orbit camera): the skinned
// body, the six virtual sensors and the 15 UWB pair lines coloured by occlusion.
import * as THREE from 'three';
import type { ViewerClip } from '../shared/viewer-clip';
import type { AvatarScene, Vec3 } from '../render/avatar-scene';
import { sceneInElement } from './scene-in-element';

const GREEN = new THREE.Color(0x22c55e);
const RED = new THREE.Color(0xef4444);

export class ClipViewer {
  /** The clip being played; null until `load` has resolved. */
  clip: ViewerClip | null = null;
  /** Current frame (index into `clip.frames`); -1 while the rest pose (T-pose) is shown. */
  frame = -1;
  /** Whether the clip advances with time. */
  playing = false;

  readonly avatar: AvatarScene;
  /** Canvas the scene is drawn into (size follows its container, CSS pixels). */
  readonly canvas: HTMLCanvasElement;
  /** The six sensor boxes (6 × 4 × 6 cm), drawn over the body (a wrist node is often behind it). */
  private readonly sensorBoxes: THREE.Mesh[] = [];
  /** The 15 pair lines: 30 vertices, positions in metres, colours per vertex. */
  private readonly pairLines: THREE.LineSegments;
  /** Clip time at the last animation step, seconds. */
  private clipTimeS = 0;
  /** Timestamp of the last animation step, ms (requestAnimationFrame clock); null when stopped. */
  private lastTickMs: number | null = null;
  private rafId = 0;
  private readonly listeners = new Set<(frame: number) => void>();
  private disposed = false;

  constructor(container: HTMLElement) {
    this.avatar = sceneInElement(container, { preserveDrawingBuffer: true });
    this.canvas = this.avatar.canvas as HTMLCanvasElement; // sceneInElement draws into a page canvas
    const scene = this.avatar.scene;
    const boxGeometry = new THREE.BoxGeometry(0.06, 0.04, 0.06);
    const boxMaterial = new THREE.MeshStandardMaterial({ color: 0x38bdf8, roughness: 0.5, depthTest: false, transparent: true });
    for (let i = 0; i < 6; i++) {
      const box = new THREE.Mesh(boxGeometry, boxMaterial);
      box.renderOrder = 2;
      box.visible = false;
      this.sensorBoxes.push(box);
      scene.add(box);
    }
    const lineGeometry = new THREE.BufferGeometry();
    lineGeometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(30 * 3), 3));
    lineGeometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(30 * 3), 3));
    // Drawn over the body so occluded (red) lines stay visible.
    this.pairLines = new THREE.LineSegments(
      lineGeometry,
      new THREE.LineBasicMaterial({ vertexColors: true, depthTest: false, transparent: true, opacity: 0.9 }),
    );
    this.pairLines.renderOrder = 1;
    this.pairLines.frustumCulled = false;
    this.pairLines.visible = false;
    scene.add(this.pairLines);
  }

  /** Loads the avatar and the clip; resolves once both are in the scene and drawn. */
  async load(glbUrl: string, clipUrl: string): Promise<void> {
    const [, clip] = await Promise.all([
      this.avatar.loadBody(glbUrl),
      fetch(clipUrl).then((r) => {
        if (!r.ok) throw new Error(`${clipUrl}: HTTP ${r.status}`);
        return r.json() as Promise<ViewerClip>;
      }),
    ]);
    if (this.disposed) return;
    this.clip = clip;
    this.render();
  }

  /** Names of the skeleton's bones, in the GLB's skin order. */
  boneNames(): string[] {
    return this.avatar.boneNames();
  }

  /** World positions of the 24 joints (SMPL order), metres. */
  joints(): Vec3[] {
    return this.avatar.joints();
  }

  /** Axis-aligned box of the skinned mesh in the current pose, metres. */
  meshBox(): { min: Vec3; max: Vec3 } {
    return this.avatar.meshBox();
  }

  /** Calls `cb` with the frame index after every frame change. */
  onFrame(cb: (frame: number) => void): () => void {
    this.listeners.add(cb);
    return () => this.listeners.delete(cb);
  }

  /** Shows the rest pose (T-pose) at the origin, without sensors; stops playing. */
  showRestPose(): void {
    this.pause();
    this.avatar.setRestPose();
    this.sensorBoxes.forEach((s) => (s.visible = false));
    this.pairLines.visible = false;
    this.frame = -1;
    this.changed();
  }

  /** Poses the avatar, sensors and pair lines at clip frame `index` (clamped). */
  setFrame(index: number): void {
    const clip = this.clip;
    if (!clip || this.avatar.bones.length === 0) return;
    const k = Math.max(0, Math.min(clip.frames.length - 1, Math.round(index)));
    const f = clip.frames[k]!;
    this.avatar.setPose(f.rot_wxyz.flat(), 0, f.root_m);
    const pos = this.pairLines.geometry.getAttribute('position') as THREE.BufferAttribute;
    const col = this.pairLines.geometry.getAttribute('color') as THREE.BufferAttribute;
    f.sensors_m.forEach((p, i) => {
      const box = this.sensorBoxes[i]!;
      box.position.fromArray(p);
      box.visible = true;
    });
    clip.pairs.forEach(([a, b], i) => {
      const colour = f.occluded[i]! < clip.occluded_threshold ? GREEN : RED;
      for (const [v, s] of [[2 * i, a], [2 * i + 1, b]] as const) {
        const p = f.sensors_m[s]!;
        pos.setXYZ(v, p[0], p[1], p[2]);
        col.setXYZ(v, colour.r, colour.g, colour.b);
      }
    });
    pos.needsUpdate = true;
    col.needsUpdate = true;
    this.pairLines.visible = true;
    this.frame = k;
    this.clipTimeS = k / clip.fps;
    this.changed();
  }

  /** Plays the clip from the current frame, looping. */
  play(): void {
    if (!this.clip || this.playing) return;
    if (this.frame < 0) this.setFrame(0);
    this.playing = true;
    this.lastTickMs = null;
    this.rafId = requestAnimationFrame((t) => this.tick(t));
  }

  pause(): void {
    this.playing = false;
    cancelAnimationFrame(this.rafId);
    this.lastTickMs = null;
  }

  /** Draws the scene now. */
  render(): void {
    if (!this.disposed) this.avatar.render();
  }

  /** Stops playing and releases the renderer and everything in the scene. */
  dispose(): void {
    if (this.disposed) return;
    this.pause();
    this.disposed = true;
    this.listeners.clear();
    this.avatar.dispose();
  }

  private tick(nowMs: number): void {
    if (!this.playing || !this.clip) return;
    if (this.lastTickMs !== null) {
      const durationS = this.clip.frames.length / this.clip.fps;
      this.clipTimeS = (this.clipTimeS + (nowMs - this.lastTickMs) / 1000) % durationS;
      const k = Math.floor(this.clipTimeS * this.clip.fps);
      if (k !== this.frame) {
        const t = this.clipTimeS;
        this.setFrame(k);
        this.clipTimeS = t;
      }
    }
    this.lastTickMs = nowMs;
    this.rafId = requestAnimationFrame((t) => this.tick(t));
  }

  private changed(): void {
    this.render();
    for (const cb of this.listeners) cb(this.frame);
  }
}
