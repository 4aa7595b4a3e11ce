// Export maths checked against three.js: the BVH Euler angles compose back (Rz·Rx·Ry, as
// BVHLoader does) to the quaternion, gimbal lock included; axis-angle of the .npz.
import * as THREE from 'three';
import { describe, expect, it } from 'vitest';
import { quatToZxyDegrees } from './bvh';
import { quatToAxisAngle } from './npz';

const rad = Math.PI / 180;
const compose = ([z, x, y]: [number, number, number]) =>
  new THREE.Quaternion()
    .setFromAxisAngle(new THREE.Vector3(0, 0, 1), z * rad)
    .multiply(new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), x * rad))
    .multiply(new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 1, 0), y * rad));

describe('export rotations', () => {
  it('ZXY Euler angles round-trip every rotation within 1e-4° (gimbal lock included)', () => {
    let seed = 7;
    const rnd = () => ((seed = (seed * 16807) % 2147483647) / 2147483647) * 2 - 1;
    const cases = Array.from({ length: 500 }, () => new THREE.Quaternion(rnd(), rnd(), rnd(), rnd()).normalize());
    cases.push(compose([30, 90, 10]), compose([-45, -90, 0]), new THREE.Quaternion());
    for (const q of cases) {
      const back = compose(quatToZxyDegrees(q.w, q.x, q.y, q.z));
      expect(back.angleTo(q) / rad).toBeLessThan(1e-4);
    }
  });

  it('axis-angle of a quaternion', () => {
    const q = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0.6, 0.8), 2.5);
    const v = quatToAxisAngle(q.w, q.x, q.y, q.z);
    expect(Math.hypot(...v)).toBeCloseTo(2.5, 12);
    expect(v[1] / 2.5).toBeCloseTo(0.6, 12);
    // q and -q are one rotation: the shorter angle comes out.
    const n = quatToAxisAngle(-q.w, -q.x, -q.y, -q.z);
    n.forEach((c, i) => expect(c).toBeCloseTo(v[i]!, 12));
    expect(quatToAxisAngle(1, 0, 0, 0)).toEqual([0, 0, 0]);
  });
});
