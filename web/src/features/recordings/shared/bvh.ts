// BVH of the canonical skeleton (body.json rest offsets, docs/body-json.md): every joint
// frame is the world axes at rest (SMPL zero-pose convention), so a joint's BVH rotation
// is its local pose rotation unchanged. Channels Zrotation Xrotation Yrotation (R = Rz·Rx·Ry,
// the order three.js BVHLoader and Blender compose them in), degrees; root translation
// Xposition Yposition Zposition in metres, y up (Blender imports it at scale 1).
import body from '../../../../../core-rs/crates/uip-body/data/body.json';
import { SMPL_JOINTS, SMPL_PARENTS } from '../../viewer/shared/smpl';
import { ROT_LEN, type PoseFrames } from './pose-frames';

/** Rest offset of each joint from its parent, metres, for a body of `heightM`. */
export function canonicalOffsets(heightM = body.reference_height_m): [number, number, number][] {
  const scale = heightM / body.reference_height_m;
  return SMPL_JOINTS.map((name, i) => {
    const j = body.joints[i];
    if (!j || j.name !== name) throw new Error(`body.json: joint ${i} is ${j?.name}, expected ${name}`);
    return j.offset_m.map((v: number) => v * scale) as [number, number, number];
  });
}

const DEG = 180 / Math.PI;

/** Z, X, Y angles (degrees) with R(q) = Rz(z)·Rx(x)·Ry(y). */
export function quatToZxyDegrees(w: number, x: number, y: number, z: number): [number, number, number] {
  // Rotation matrix entries needed (row, column).
  const m12 = 2 * (x * y - w * z);
  const m22 = 1 - 2 * (x * x + z * z);
  const m31 = 2 * (x * z - w * y);
  const m32 = 2 * (y * z + w * x);
  const m33 = 1 - 2 * (x * x + y * y);
  const m11 = 1 - 2 * (y * y + z * z);
  const m21 = 2 * (x * y + w * z);
  const ax = Math.asin(Math.max(-1, Math.min(1, m32)));
  if (Math.abs(m32) < 0.9999999) return [Math.atan2(-m12, m22) * DEG, ax * DEG, Math.atan2(-m31, m33) * DEG];
  return [Math.atan2(m21, m11) * DEG, ax * DEG, 0]; // gimbal lock: fold y into z
}

const fmt = (v: number) => (Math.abs(v) < 5e-7 ? '0' : v.toFixed(6));

export function writeBvh(pose: PoseFrames, heightM?: number): string {
  const offsets = canonicalOffsets(heightM);
  const children = SMPL_JOINTS.map((_, i) => SMPL_PARENTS.flatMap((p, c) => (p === i ? [c] : [])));
  const lines: string[] = ['HIERARCHY'];
  const order: number[] = [];
  const visit = (j: number, depth: number) => {
    const pad = '  '.repeat(depth);
    order.push(j);
    const isRoot = SMPL_PARENTS[j] === -1;
    lines.push(`${pad}${isRoot ? 'ROOT' : 'JOINT'} ${SMPL_JOINTS[j]}`, `${pad}{`);
    const o = isRoot ? [0, 0, 0] : offsets[j]!;
    lines.push(`${pad}  OFFSET ${o.map(fmt).join(' ')}`);
    lines.push(
      isRoot
        ? `${pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation`
        : `${pad}  CHANNELS 3 Zrotation Xrotation Yrotation`,
    );
    if (children[j]!.length === 0) lines.push(`${pad}  End Site`, `${pad}  {`, `${pad}    OFFSET 0 0 0`, `${pad}  }`);
    for (const c of children[j]!) visit(c, depth + 1);
    lines.push(`${pad}}`);
  };
  visit(0, 0);
  lines.push('MOTION', `Frames: ${pose.count}`, `Frame Time: ${(1 / pose.fps).toFixed(7)}`);
  for (let f = 0; f < pose.count; f++) {
    const row: number[] = [pose.rootM[f * 3]!, pose.rootM[f * 3 + 1]!, pose.rootM[f * 3 + 2]!];
    for (const j of order) {
      const q = f * ROT_LEN + j * 4;
      row.push(...quatToZxyDegrees(pose.rotWxyz[q]!, pose.rotWxyz[q + 1]!, pose.rotWxyz[q + 2]!, pose.rotWxyz[q + 3]!));
    }
    lines.push(row.map(fmt).join(' '));
  }
  return lines.join('\n') + '\n';
}
