import * as THREE from 'three';
import { describe, expect, it } from 'vitest';
import { CpuSkinnedCopy } from './cpu-skin';

/** A bent two-bone arm: vertices along x, weights blending over the elbow. */
function arm(): THREE.SkinnedMesh {
  const n = 21;
  const pos: number[] = [];
  const nrm: number[] = [];
  const idx: number[] = [];
  const wts: number[] = [];
  for (let i = 0; i < n; i++) {
    const x = (2 * i) / (n - 1);
    pos.push(x, 0.1 * Math.sin(i), 0.05 * i);
    const d = new THREE.Vector3(0.3, 1, 0.2 * Math.cos(i)).normalize();
    nrm.push(d.x, d.y, d.z);
    const w = THREE.MathUtils.clamp((x - 0.7) / 0.6, 0, 1);
    idx.push(0, 1, 0, 0);
    wts.push(1 - w, w, 0, 0);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
  g.setAttribute('normal', new THREE.Float32BufferAttribute(nrm, 3));
  g.setAttribute('skinIndex', new THREE.Uint16BufferAttribute(idx, 4));
  g.setAttribute('skinWeight', new THREE.Float32BufferAttribute(wts, 4));
  const upper = new THREE.Bone();
  const lower = new THREE.Bone();
  lower.position.x = 1;
  upper.add(lower);
  const mesh = new THREE.SkinnedMesh(g, new THREE.MeshLambertMaterial());
  mesh.position.set(0.2, 0.9, -0.3);
  mesh.add(upper);
  mesh.bind(new THREE.Skeleton([upper, lower]));
  return mesh;
}

describe('CpuSkinnedCopy', () => {
  it("skins positions as three.js's own applyBoneTransform does, and rotates normals with the blend", () => {
    const mesh = arm();
    const scene = new THREE.Scene().add(mesh);
    const copy = new CpuSkinnedCopy(mesh);
    scene.add(copy.mesh);
    const [upper, lower] = mesh.skeleton.bones;
    upper!.quaternion.setFromEuler(new THREE.Euler(0.3, -0.4, 0.5));
    upper!.position.set(0.1, 0.2, 0);
    lower!.quaternion.setFromAxisAngle(new THREE.Vector3(0, 0, 1), 1.1);
    scene.updateMatrixWorld(true);
    copy.update();
    const got = copy.mesh.geometry.getAttribute('position');
    const gotN = copy.mesh.geometry.getAttribute('normal');
    const rest = mesh.geometry.getAttribute('position');
    const v = new THREE.Vector3();
    let moved = 0;
    for (let i = 0; i < rest.count; i++) {
      mesh.applyBoneTransform(i, v.fromBufferAttribute(rest, i));
      expect(got.getX(i)).toBeCloseTo(v.x, 5);
      expect(got.getY(i)).toBeCloseTo(v.y, 5);
      expect(got.getZ(i)).toBeCloseTo(v.z, 5);
      moved = Math.max(moved, v.distanceTo(new THREE.Vector3().fromBufferAttribute(rest, i)));
      expect(Math.hypot(gotN.getX(i), gotN.getY(i), gotN.getZ(i))).toBeCloseTo(1, 6);
    }
    expect(moved).toBeGreaterThan(0.5);
    // A vertex wholly on the upper bone: its normal turns with that bone alone.
    const n0 = new THREE.Vector3().fromBufferAttribute(mesh.geometry.getAttribute('normal'), 0).applyQuaternion(upper!.quaternion);
    expect(gotN.getX(0)).toBeCloseTo(n0.x, 5);
    expect(gotN.getY(0)).toBeCloseTo(n0.y, 5);
    expect(gotN.getZ(0)).toBeCloseTo(n0.z, 5);
    // Drawn where the skinned mesh would be: same transform.
    expect(copy.mesh.matrixWorld.equals(mesh.matrixWorld)).toBe(true);
  });
});
