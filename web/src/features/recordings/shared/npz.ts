// SMPL-style `.npz` in AMASS's key names: `poses` (N × 3 per joint, axis-angle, SMPL joint
// order), `trans` (N × 3, m), `betas` (16 zeros: the canonical body is not an SMPL
// shape), `gender` ("neutral"), `mocap_framerate`. AMASS is z up: the y-up world is
// turned by +90° about x (y → z), applied to the root rotation and the translation, so
// `uip_core.import_smpl(up=Z)` and AMASS tools read it the right way up. `trans` is the
// pelvis position (the canonical body has no SMPL shape to subtract a joint offset for).
// `.npy` entries are version 1.0, little-endian float64; the zip is stored (no deflate).
import { zipSync } from 'fflate';
import { JOINTS } from '../../../generated/layout';
import { ROT_LEN, type PoseFrames } from './pose-frames';

/** Axis-angle values per frame of `poses` (3 per joint). */
const AXIS_ANGLE_LEN = 3 * JOINTS.length;

function npy(descr: string, shape: number[], data: Uint8Array): Uint8Array {
  const shapeText = shape.length === 1 ? `(${shape[0]},)` : `(${shape.join(', ')})`;
  let header = `{'descr': '${descr}', 'fortran_order': False, 'shape': ${shapeText}, }`;
  const total = 10 + header.length + 1;
  header += ' '.repeat((64 - (total % 64)) % 64) + '\n';
  const out = new Uint8Array(10 + header.length + data.length);
  out.set([0x93, 0x4e, 0x55, 0x4d, 0x50, 0x59, 1, 0], 0); // \x93NUMPY v1.0
  new DataView(out.buffer).setUint16(8, header.length, true);
  out.set(new TextEncoder().encode(header), 10);
  out.set(data, 10 + header.length);
  return out;
}

const f64 = (a: Float64Array) => new Uint8Array(a.buffer, a.byteOffset, a.byteLength);

/** Axis-angle (rotation vector) of a unit quaternion w x y z. */
export function quatToAxisAngle(w: number, x: number, y: number, z: number): [number, number, number] {
  if (w < 0) [w, x, y, z] = [-w, -x, -y, -z];
  const s = Math.hypot(x, y, z);
  if (s < 1e-12) return [2 * x, 2 * y, 2 * z];
  const angle = 2 * Math.atan2(s, w);
  return [(x / s) * angle, (y / s) * angle, (z / s) * angle];
}

/** +90° about x (y up → z up), w x y z. */
const YUP_TO_ZUP = [Math.SQRT1_2, Math.SQRT1_2, 0, 0] as const;

function mul(a: readonly number[], b: readonly number[]): [number, number, number, number] {
  const [aw, ax, ay, az] = a as [number, number, number, number];
  const [bw, bx, by, bz] = b as [number, number, number, number];
  return [
    aw * bw - ax * bx - ay * by - az * bz,
    aw * bx + ax * bw + ay * bz - az * by,
    aw * by - ax * bz + ay * bw + az * bx,
    aw * bz + ax * by - ay * bx + az * bw,
  ];
}

export function writeSmplNpz(pose: PoseFrames): Uint8Array {
  const n = pose.count;
  const poses = new Float64Array(n * AXIS_ANGLE_LEN);
  const trans = new Float64Array(n * 3);
  for (let f = 0; f < n; f++) {
    for (let j = 0; j < JOINTS.length; j++) {
      const q = Array.from(pose.rotWxyz.subarray(f * ROT_LEN + j * 4, f * ROT_LEN + j * 4 + 4));
      const r = j === 0 ? mul(YUP_TO_ZUP, q) : (q as [number, number, number, number]);
      poses.set(quatToAxisAngle(...r), f * AXIS_ANGLE_LEN + j * 3);
    }
    const [x, y, z] = [pose.rootM[f * 3]!, pose.rootM[f * 3 + 1]!, pose.rootM[f * 3 + 2]!];
    trans.set([x, -z, y], f * 3);
  }
  const gender = new Uint8Array(4 * 7);
  [...'neutral'].forEach((c, i) => new DataView(gender.buffer).setUint32(i * 4, c.charCodeAt(0), true));
  return zipSync(
    {
      'poses.npy': npy('<f8', [n, AXIS_ANGLE_LEN], f64(poses)),
      'trans.npy': npy('<f8', [n, 3], f64(trans)),
      'betas.npy': npy('<f8', [16], f64(new Float64Array(16))),
      'gender.npy': npy('<U7', [], gender),
      'mocap_framerate.npy': npy('<f8', [], f64(Float64Array.of(pose.fps))),
    },
    { level: 0 },
  );
}
