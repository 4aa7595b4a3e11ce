// The body for software WebGL: the same mesh with a quarter of its triangles. On a
// software rasteriser (SwiftShader, llvmpipe) the body's triangles are most of a frame's
// cost, and the page waits for each frame (avatar-scene.ts); at lite mode's ~480 × 270
// pixels the full 27k-triangle body is more detail than the pixels show. The simplifier
// is meshoptimizer's (edge collapse that keeps a subset of the original vertices, so
// skin weights and normals carry over exactly); it is loaded only in lite mode.
import * as THREE from 'three';

/** Share of the body's triangles drawn in lite mode. */
export const LITE_TRIANGLE_SHARE = 0.25;
/** Largest deviation the simplifier may introduce, as a share of the mesh's extent (1.75 m: ~1.4 cm). */
const MAX_ERROR = 0.008;

/** A copy of `g` (indexed) with about `share` of its triangles, every vertex attribute kept
 * for the vertices that remain. Throws on a non-indexed or interleaved geometry. */
export async function simplifiedGeometry(g: THREE.BufferGeometry, share = LITE_TRIANGLE_SHARE): Promise<THREE.BufferGeometry> {
  const { MeshoptSimplifier } = await import('meshoptimizer/simplifier');
  await MeshoptSimplifier.ready;
  const index = g.getIndex();
  const position = g.getAttribute('position');
  if (!index || !(position instanceof THREE.BufferAttribute)) throw new Error('simplify: needs an indexed geometry with plain positions');
  const target = Math.max(3, 3 * Math.round((share * index.count) / 3));
  const [kept] = MeshoptSimplifier.simplify(
    Uint32Array.from(index.array as ArrayLike<number>),
    Float32Array.from(position.array as ArrayLike<number>),
    3,
    target,
    MAX_ERROR,
  );
  // Drop the vertices no triangle uses any more (CPU skinning visits every vertex).
  const [remap, count] = MeshoptSimplifier.compactMesh(kept);
  const out = new THREE.BufferGeometry();
  for (const [name, attr] of Object.entries(g.attributes)) {
    if (!(attr instanceof THREE.BufferAttribute)) throw new Error(`simplify: attribute ${name} is interleaved`);
    const k = attr.itemSize;
    const src = attr.array;
    const dst = new (src.constructor as new (n: number) => typeof src)(count * k);
    for (let v = 0; v < remap.length; v++) {
      const to = remap[v]!;
      if (to === 0xffffffff) continue;
      for (let c = 0; c < k; c++) dst[to * k + c] = src[v * k + c]!;
    }
    out.setAttribute(name, new THREE.BufferAttribute(dst, k, attr.normalized));
  }
  out.setIndex(new THREE.BufferAttribute(count <= 65536 ? Uint16Array.from(kept) : kept, 1));
  out.computeBoundingBox();
  out.computeBoundingSphere();
  return out;
}
