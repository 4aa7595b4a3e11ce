// Recordings made before the frame fields took the core's names (docs/recording-format.md
// "Frame names"): their manifests say `quat_world_xyzw` (x y z w order), `pose_wxyz` and
// `root_m`. Reading one maps them to today's names, so replay, re-processing, comparison
// and every export see one set of fields:
// - `quat_world_xyzw` -> `ori_world_wxyz`, each quaternion reordered to w x y z;
// - `pose_wxyz` -> `pose_local_wxyz` (the same values);
// - `root_m` (the world pelvis) -> `root_pos_m`; such a recording has no
//   `model.pelvis_rest_m`, and the world pelvis is root_pos_m plus a zero rest.
import { layoutRange, type FrameLayout } from '../../live-capture/shared/pipeline-config';

/** Old name -> today's, for the fields whose values keep their order. */
const RENAMED: Record<string, string> = { pose_wxyz: 'pose_local_wxyz', root_m: 'root_pos_m' };

/** `layout` under today's names, and `frames` with every old x y z w quaternion put in
 * w x y z order (a copy when anything changes; the input is left as it was). */
export function withCurrentNames(layout: FrameLayout, frames: Float32Array): { layout: FrameLayout; frames: Float32Array } {
  const xyzw = layoutRange(layout, 'quat_world_xyzw');
  const old = Object.keys(RENAMED).filter((k) => k in layout);
  if (!xyzw && old.length === 0) return { layout, frames };
  const out: FrameLayout = { ...layout };
  for (const k of old) {
    out[RENAMED[k]!] = out[k];
    delete out[k];
  }
  let data = frames;
  if (xyzw) {
    out.ori_world_wxyz = out.quat_world_xyzw;
    delete out.quat_world_xyzw;
    data = frames.slice();
    const [at, len] = xyzw;
    for (let base = 0; base + layout.stride <= data.length; base += layout.stride) {
      for (let q = base + at; q + 4 <= base + at + len; q += 4) {
        const w = data[q + 3]!;
        data.copyWithin(q + 1, q, q + 3);
        data[q] = w;
      }
    }
  }
  return { layout: out, frames: data };
}

/** The model's pelvis rest a recording's manifest names (`model.pelvis_rest_m`); zero
 * where it names none (a recording from before the field, whose pelvis is in the world). */
export function pelvisRestOf(manifest: { model: { [k: string]: unknown } | null }): [number, number, number] {
  const r = manifest.model?.pelvis_rest_m;
  return Array.isArray(r) && r.length === 3 && r.every((v) => typeof v === 'number' && Number.isFinite(v)) ? (r as [number, number, number]) : [0, 0, 0];
}
