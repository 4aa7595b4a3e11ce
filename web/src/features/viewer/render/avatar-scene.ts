// The avatar on its stage: public/avatar/body.glb (24 SMPL-named bones) over a ground
// grid with a shadow, lit, with an orbit camera that can follow the body. Shared by the
// live view (drawn in the avatar worker, render/avatar-host.ts) and the clip viewer page
// (ClipViewer, on the page; client/scene-in-element.ts sets it up there). No DOM: it
// draws into an HTML or an offscreen canvas and takes its pointer events from the
// element or a proxy of it (element-proxy.ts).
//
// The avatar's rest pose is the T-pose with every joint frame equal to the world axes,
// so a local joint rotation (SMPL sense) is the bone's quaternion as it is, and the root
// translation is the pelvis bone's position (the pelvis is a scene root).
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { SMPL_JOINTS } from '../shared/smpl';
import { CpuSkinnedCopy } from './cpu-skin';
import { simplifiedGeometry } from './lite-body';

export type Vec3 = [number, number, number];

/** Drawing-buffer pixels in lite mode (≈ 480 × 270). */
const LITE_PIXELS = 480 * 270;

/** A 2D canvas or a GL probe, in a worker or on the page (a DOM canvas only where there
 * is no OffscreenCanvas, which means the page). */
function scratchCanvas(size: number): OffscreenCanvas | HTMLCanvasElement {
  if (typeof OffscreenCanvas !== 'undefined') return new OffscreenCanvas(size, size);
  const c = document.createElement('canvas');
  c.width = c.height = size;
  return c;
}

/** What OrbitControls listens to: the canvas element, or its proxy in a worker. */
export type PointerSource = HTMLElement;

/** True when WebGL runs on a software rasteriser (SwiftShader, llvmpipe): a laptop
 * without a usable GPU, or headless Chromium. There the shadow pass and multisampling
 * cost more than the whole body, so the scene draws a soft blob shadow instead. */
export function softwareRenderer(): boolean {
  const gl = scratchCanvas(1).getContext('webgl2') as WebGL2RenderingContext | null;
  if (!gl) return true;
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  const name = String(info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER));
  gl.getExtension('WEBGL_lose_context')?.loseContext();
  return /swiftshader|llvmpipe|softpipe|software/i.test(name);
}

export class AvatarScene {
  /** Canvas the scene is drawn into. */
  readonly canvas: HTMLCanvasElement | OffscreenCanvas;
  readonly scene = new THREE.Scene();
  /** Perspective camera: 45° vertical field of view, near 0.05 m, far 100 m. */
  readonly camera = new THREE.PerspectiveCamera(45, 1, 0.05, 100);
  readonly controls: OrbitControls;
  /** Keep the orbit target over the pelvis as the body moves. */
  followBody = true;
  /** Bones by SMPL joint index (SMPL_JOINTS order). */
  bones: THREE.Bone[] = [];
  /** Rest position of each bone relative to its parent, metres. */
  restPositions: THREE.Vector3[] = [];
  mesh: THREE.SkinnedMesh | null = null;
  /** Software rendering: no shadow map, no multisampling, a blob shadow under the body,
   * a body with a quarter of the triangles skinned on the CPU, at most LITE_PIXELS drawn. */
  readonly lite: boolean;
  readonly #renderer: THREE.WebGLRenderer;
  /** Lite mode: the body skinned on the CPU and drawn as a static mesh. */
  #cpuSkin: CpuSkinnedCopy | undefined;
  /** The bones moved since the CPU skin was last computed. */
  #poseChanged = true;
  /** A redraw is due at the next animation frame (the camera moved), unless one came first. */
  #redrawDue = false;
  readonly #sun: THREE.DirectionalLight;
  readonly #blob: THREE.Mesh | undefined;
  /** Called once by `dispose` (whoever set the scene up undoes its part). */
  onDispose: (() => void) | undefined;
  #disposed = false;

  /** Draws into `canvas`; the orbit camera follows `pointers` (the canvas, or its proxy). */
  constructor(canvas: HTMLCanvasElement | OffscreenCanvas, pointers: PointerSource, opts: { lite?: boolean; preserveDrawingBuffer?: boolean } = {}) {
    this.lite = opts.lite ?? softwareRenderer();
    this.#renderer = new THREE.WebGLRenderer({
      canvas,
      antialias: !this.lite,
      powerPreference: 'high-performance',
      preserveDrawingBuffer: opts.preserveDrawingBuffer ?? false,
    });
    this.#renderer.outputColorSpace = THREE.SRGBColorSpace;
    this.#renderer.shadowMap.enabled = !this.lite;
    this.#renderer.shadowMap.type = THREE.PCFShadowMap;
    this.canvas = canvas;

    this.scene.background = new THREE.Color(0x1f2430);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x445066, 1.6));
    this.#sun = new THREE.DirectionalLight(0xffffff, 2.2);
    this.#sun.position.set(2, 4, 3);
    this.#sun.castShadow = !this.lite;
    this.#sun.shadow.mapSize.set(1024, 1024);
    // A 4 m square of shadow around the body (the light follows it).
    Object.assign(this.#sun.shadow.camera, { left: -2, right: 2, top: 2, bottom: -2, near: 0.5, far: 12 });
    this.scene.add(this.#sun, this.#sun.target);
    // Ground: 10 m grid with 0.5 m cells, and a plane that only shows shadows.
    this.scene.add(new THREE.GridHelper(10, 20, 0x8a93a6, 0x4a5263));
    const ground = new THREE.Mesh(new THREE.PlaneGeometry(40, 40), new THREE.ShadowMaterial({ opacity: 0.35 }));
    ground.rotation.x = -Math.PI / 2;
    ground.position.y = -0.001;
    ground.receiveShadow = true;
    if (!this.lite) this.scene.add(ground);
    else {
      // Blob shadow: a radial gradient disc under the pelvis.
      const c = scratchCanvas(64);
      const g = c.getContext('2d') as CanvasRenderingContext2D | OffscreenCanvasRenderingContext2D;
      const grad = g.createRadialGradient(32, 32, 0, 32, 32, 32);
      grad.addColorStop(0, 'rgba(0,0,0,0.45)');
      grad.addColorStop(1, 'rgba(0,0,0,0)');
      g.fillStyle = grad;
      g.fillRect(0, 0, 64, 64);
      this.#blob = new THREE.Mesh(
        new THREE.PlaneGeometry(0.9, 0.9),
        new THREE.MeshBasicMaterial({ map: new THREE.CanvasTexture(c), transparent: true, depthWrite: false }),
      );
      this.#blob.rotation.x = -Math.PI / 2;
      this.#blob.position.y = 0.002;
      this.scene.add(this.#blob);
    }

    this.camera.position.set(2.2, 1.5, 3.2);
    this.controls = new OrbitControls(this.camera, pointers);
    this.controls.target.set(0, 0.9, 0);
    this.controls.enableDamping = false;
    // The camera moved (a drag, the wheel, following the body): draw at the next frame,
    // once. Drawing at once drew every pose twice in a render loop (`follow` moves the
    // camera, then the loop draws) and every pointer event of a drag.
    this.controls.addEventListener('change', () => this.#requestRedraw());
    this.controls.update();
  }

  /** Loads the body into the scene (rest pose). */
  async loadBody(glbUrl: string): Promise<void> {
    const gltf = await new GLTFLoader().loadAsync(glbUrl);
    if (this.#disposed) return;
    let mesh: THREE.SkinnedMesh | null = null;
    gltf.scene.traverse((o) => {
      if ((o as THREE.SkinnedMesh).isSkinnedMesh) mesh = o as THREE.SkinnedMesh;
    });
    if (!mesh) throw new Error(`${glbUrl}: no skinned mesh`);
    this.mesh = mesh as THREE.SkinnedMesh;
    // The body walks away from the origin; its rest bounding sphere would cull it.
    this.mesh.frustumCulled = false;
    this.mesh.castShadow = !this.lite;
    if (this.lite) {
      // Per-vertex (Lambert) lighting: a software rasteriser spends its time per pixel,
      // and the physically based material is several times dearer there.
      const old = this.mesh.material as THREE.MeshStandardMaterial;
      this.mesh.material = new THREE.MeshLambertMaterial({ color: old.color, map: old.map ?? null });
      old.dispose();
      // A quarter of the triangles (lite-body.ts), skinned on the CPU: software GL's
      // vertex-shader skinning stalls the page (cpu-skin.ts).
      const full = this.mesh.geometry;
      this.mesh.geometry = await simplifiedGeometry(full);
      full.dispose();
      if (this.#disposed) return;
      this.#cpuSkin = new CpuSkinnedCopy(this.mesh);
      this.mesh.parent!.add(this.#cpuSkin.mesh);
      this.mesh.visible = false;
    }
    const byName = new Map(this.mesh.skeleton.bones.map((b) => [b.name, b]));
    this.bones = SMPL_JOINTS.map((name) => {
      const bone = byName.get(name);
      if (!bone) throw new Error(`${glbUrl}: no bone ${name}`);
      return bone;
    });
    this.restPositions = this.bones.map((b) => b.position.clone());
    this.scene.add(gltf.scene);
    this.render();
  }

  /** Poses the body: `rotWxyz` holds 24 local rotations (w x y z each, SMPL order) from
   * `offset`; `root` is the pelvis position, m. Does not draw. */
  setPose(rotWxyz: ArrayLike<number>, offset: number, root: ArrayLike<number>, rootOffset = 0): void {
    this.bones.forEach((b, j) => {
      const k = offset + 4 * j;
      b.quaternion.set(rotWxyz[k + 1]!, rotWxyz[k + 2]!, rotWxyz[k + 3]!, rotWxyz[k]!).normalize();
    });
    this.bones[0]?.position.set(root[rootOffset]!, root[rootOffset + 1]!, root[rootOffset + 2]!);
    this.#poseChanged = true;
    if (this.#blob) this.#blob.position.set(root[rootOffset]!, 0.002, root[rootOffset + 2]!);
    if (this.followBody && this.bones[0]) this.follow(this.bones[0].position);
  }

  /** The rest pose (T-pose) at the origin. */
  setRestPose(): void {
    this.bones.forEach((b, i) => {
      b.quaternion.identity();
      b.position.copy(this.restPositions[i]!);
    });
    this.#poseChanged = true;
    if (this.restPositions[0]) this.follow(this.restPositions[0]);
  }

  /** Names of the skeleton's bones, in the GLB's skin order. */
  boneNames(): string[] {
    return this.mesh?.skeleton.bones.map((b) => b.name) ?? [];
  }

  /** World positions of the 24 joints (SMPL order), metres. */
  joints(): Vec3[] {
    this.scene.updateMatrixWorld(true);
    const p = new THREE.Vector3();
    return this.bones.map((b) => b.getWorldPosition(p).toArray() as Vec3);
  }

  /** Axis-aligned box of the skinned mesh in the current pose, metres. */
  meshBox(): { min: Vec3; max: Vec3 } {
    if (!this.mesh) throw new Error('not loaded');
    this.scene.updateMatrixWorld(true);
    this.mesh.computeBoundingBox();
    const box = this.mesh.boundingBox!.clone().applyMatrix4(this.mesh.matrixWorld);
    return { min: box.min.toArray() as Vec3, max: box.max.toArray() as Vec3 };
  }

  /** Moves the orbit target (and the camera and the shadow light with it) over `root`, keeping the view. */
  follow(root: THREE.Vector3): void {
    const target = new THREE.Vector3(root.x, 0.9, root.z);
    const shift = target.clone().sub(this.controls.target);
    this.camera.position.add(shift);
    this.controls.target.copy(target);
    this.#sun.position.add(shift);
    this.#sun.target.position.copy(target).setY(0);
    this.controls.update();
  }

  /** Draws the scene now. */
  render(): void {
    if (this.#disposed) return;
    this.#redrawDue = false;
    // Re-skin only after the bones moved: most redraws (orbit, resize, no new pose) keep the pose.
    if (this.#cpuSkin && this.#poseChanged) {
      this.scene.updateMatrixWorld();
      this.#cpuSkin.update();
      this.#poseChanged = false;
    }
    this.#renderer.render(this.scene, this.camera);
  }

  #requestRedraw(): void {
    if (this.#redrawDue) return;
    this.#redrawDue = true;
    requestAnimationFrame(() => this.#redrawDue && this.render());
  }

  /** Releases the renderer, controls, geometries, materials and textures. */
  dispose(): void {
    if (this.#disposed) return;
    this.#disposed = true;
    this.controls.dispose();
    this.scene.traverse((o) => {
      const m = o as THREE.Mesh;
      m.geometry?.dispose();
      const materials = Array.isArray(m.material) ? m.material : m.material ? [m.material] : [];
      for (const mat of materials) {
        for (const value of Object.values(mat)) if (value instanceof THREE.Texture) value.dispose();
        mat.dispose();
      }
    });
    this.mesh?.skeleton.dispose();
    this.#renderer.dispose();
    this.onDispose?.();
  }

  /** The drawing's size in CSS pixels and the display's device pixel ratio; draws. */
  setSize(cssWidth: number, cssHeight: number, devicePixelRatio: number): void {
    const w = Math.max(1, cssWidth);
    const h = Math.max(1, cssHeight);
    // A software rasteriser's cost is its pixel count: draw at most LITE_PIXELS and let
    // the browser scale the canvas up.
    this.#renderer.setPixelRatio(this.lite ? Math.min(1, Math.sqrt(LITE_PIXELS / (w * h))) : Math.min(devicePixelRatio, 2));
    this.#renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }
}
