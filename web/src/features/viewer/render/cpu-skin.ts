// Skinning on the CPU, for software WebGL. three.js skins in the vertex shader, reading
// each vertex's four bone matrices from a float texture; SwiftShader (the software GL of
// headless and GPU-less Chromium) spends ~20 ms a frame on that for the 13k-vertex body,
// and because a software compositor reads the canvas back on the page's main thread, the
// whole page waits for it every frame. Blending the 24 bone matrices here in a plain loop
// takes well under a millisecond, and the GPU side draws a static mesh. three.js has only
// a per-vertex `applyBoneTransform` (object-allocating, positions only), hence this loop.
import * as THREE from 'three';

export class CpuSkinnedCopy {
  /** The static mesh drawn in place of the skinned one (same transform and material; the
   * caller puts it beside the skinned one, which it hides). */
  readonly mesh: THREE.Mesh;
  readonly #source: THREE.SkinnedMesh;
  readonly #restPos: Float32Array;
  readonly #restNrm: Float32Array;
  readonly #joints: ArrayLike<number>;
  readonly #weights: ArrayLike<number>;
  readonly #pos: THREE.BufferAttribute;
  readonly #nrm: THREE.BufferAttribute;
  /** Per bone: bindMatrixInverse · boneMatrix · bindMatrix, column-major 4×4. */
  readonly #blend: Float32Array;
  readonly #m = new THREE.Matrix4();

  constructor(source: THREE.SkinnedMesh) {
    const g = source.geometry;
    const attr = (name: string) => {
      const a = g.getAttribute(name);
      if (!a || a instanceof THREE.InterleavedBufferAttribute) throw new Error(`cpu skinning: no plain ${name} attribute`);
      return a as THREE.BufferAttribute;
    };
    this.#source = source;
    this.#restPos = Float32Array.from(attr('position').array as ArrayLike<number>);
    this.#restNrm = Float32Array.from(attr('normal').array as ArrayLike<number>);
    this.#joints = attr('skinIndex').array as ArrayLike<number>;
    this.#weights = attr('skinWeight').array as ArrayLike<number>;
    const geometry = new THREE.BufferGeometry();
    this.#pos = new THREE.BufferAttribute(this.#restPos.slice(), 3).setUsage(THREE.DynamicDrawUsage);
    this.#nrm = new THREE.BufferAttribute(this.#restNrm.slice(), 3).setUsage(THREE.DynamicDrawUsage);
    geometry.setAttribute('position', this.#pos);
    geometry.setAttribute('normal', this.#nrm);
    if (g.getAttribute('uv')) geometry.setAttribute('uv', g.getAttribute('uv'));
    geometry.setIndex(g.getIndex());
    this.mesh = new THREE.Mesh(geometry, source.material);
    this.mesh.name = `${source.name} (cpu skinned)`;
    this.mesh.frustumCulled = false;
    this.mesh.position.copy(source.position);
    this.mesh.quaternion.copy(source.quaternion);
    this.mesh.scale.copy(source.scale);
    this.#blend = new Float32Array(16 * source.skeleton.bones.length);
  }

  /** Re-skins from the skeleton's current pose; call after the bones' world matrices are up to date. */
  update(): void {
    const src = this.#source;
    src.skeleton.update();
    const bones = src.skeleton.boneMatrices!;
    for (let b = 0; b < src.skeleton.bones.length; b++) {
      this.#m.fromArray(bones, 16 * b).premultiply(src.bindMatrixInverse).multiply(src.bindMatrix);
      this.#m.toArray(this.#blend, 16 * b);
    }
    const M = this.#blend;
    const J = this.#joints;
    const W = this.#weights;
    const P = this.#restPos;
    const N = this.#restNrm;
    const out = this.#pos.array as Float32Array;
    const outN = this.#nrm.array as Float32Array;
    for (let v = 0, n = P.length / 3; v < n; v++) {
      const px = P[3 * v]!, py = P[3 * v + 1]!, pz = P[3 * v + 2]!;
      const nx = N[3 * v]!, ny = N[3 * v + 1]!, nz = N[3 * v + 2]!;
      let x = 0, y = 0, z = 0, a = 0, b = 0, c = 0;
      for (let k = 0; k < 4; k++) {
        const w = W[4 * v + k]!;
        if (w === 0) continue;
        const o = 16 * J[4 * v + k]!;
        x += w * (M[o]! * px + M[o + 4]! * py + M[o + 8]! * pz + M[o + 12]!);
        y += w * (M[o + 1]! * px + M[o + 5]! * py + M[o + 9]! * pz + M[o + 13]!);
        z += w * (M[o + 2]! * px + M[o + 6]! * py + M[o + 10]! * pz + M[o + 14]!);
        a += w * (M[o]! * nx + M[o + 4]! * ny + M[o + 8]! * nz);
        b += w * (M[o + 1]! * nx + M[o + 5]! * ny + M[o + 9]! * nz);
        c += w * (M[o + 2]! * nx + M[o + 6]! * ny + M[o + 10]! * nz);
      }
      out[3 * v] = x;
      out[3 * v + 1] = y;
      out[3 * v + 2] = z;
      const len = Math.hypot(a, b, c) || 1;
      outN[3 * v] = a / len;
      outN[3 * v + 1] = b / len;
      outN[3 * v + 2] = c / len;
    }
    this.#pos.needsUpdate = true;
    this.#nrm.needsUpdate = true;
  }
}
