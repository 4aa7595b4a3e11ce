import { readFileSync } from 'node:fs';
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { describe, expect, it } from 'vitest';
import { simplifiedGeometry } from './lite-body';

async function bodyGeometry(): Promise<THREE.BufferGeometry> {
  const file = readFileSync(new URL('../../../../../public/avatar/body.glb', import.meta.url));
  const gltf = await new GLTFLoader().parseAsync(file.buffer.slice(file.byteOffset, file.byteOffset + file.byteLength), '');
  let mesh: THREE.SkinnedMesh | undefined;
  gltf.scene.traverse((o) => {
    if ((o as THREE.SkinnedMesh).isSkinnedMesh) mesh = o as THREE.SkinnedMesh;
  });
  return mesh!.geometry;
}

describe('simplifiedGeometry (lite body)', () => {
  it('keeps a quarter of the shipped body, its outline, and each kept vertex with all its attributes', async () => {
    const g = await bodyGeometry();
    const lite = await simplifiedGeometry(g, 0.25);
    const tris = g.getIndex()!.count / 3;
    const liteTris = lite.getIndex()!.count / 3;
    expect(liteTris).toBeGreaterThan(0.2 * tris);
    expect(liteTris).toBeLessThan(0.27 * tris);
    expect(lite.getAttribute('position').count).toBeLessThan(0.35 * g.getAttribute('position').count);
    expect(Object.keys(lite.attributes).sort()).toEqual(Object.keys(g.attributes).sort());
    // Every index points at a vertex, and every vertex is used.
    const idx = lite.getIndex()!.array;
    const used = new Uint8Array(lite.getAttribute('position').count);
    for (const i of idx) used[i] = 1;
    expect(used.every((u) => u === 1)).toBe(true);
    // Each kept vertex is an original one: same position, normal, joints and weights.
    const key = (geo: THREE.BufferGeometry, v: number) =>
      ['position', 'normal', 'skinIndex', 'skinWeight']
        .map((n) => { const a = geo.getAttribute(n); return Array.from({ length: a.itemSize }, (_, c) => a.array[v * a.itemSize + c]).join(','); })
        .join('|');
    const original = new Set(Array.from({ length: g.getAttribute('position').count }, (_, v) => key(g, v)));
    for (let v = 0; v < lite.getAttribute('position').count; v++) expect(original.has(key(lite, v))).toBe(true);
    // The outline: bounding box within 1 cm of the full body's (hands, feet, head kept).
    g.computeBoundingBox();
    const [a, b] = [g.boundingBox!, lite.boundingBox!];
    for (const axis of ['x', 'y', 'z'] as const) {
      expect(Math.abs(a.min[axis] - b.min[axis])).toBeLessThan(0.01);
      expect(Math.abs(a.max[axis] - b.max[axis])).toBeLessThan(0.01);
    }
  });
});
