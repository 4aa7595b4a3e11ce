// No frame size is written by hand in web/src: every offset, length and stride comes from
// web/src/generated/layout.ts (generated from the core's layoutJson()), so a field whose
// length changes in the core moves every reader with it. This test greps the sources for
// the sizes the layout has today (its strides, the pose's sub-sums, the model input's and
// the pose's offsets and lengths from 50 up) and for the spelled-out forms they used to take (96 + 3 + 2, 24 * 4, ...).
import { readdirSync, readFileSync, statSync } from 'node:fs';
import { join, relative } from 'node:path';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { FRAME, JOINTS, MODEL_INPUT, POSE } from '../../web/src/generated/layout';

const SRC = fileURLToPath(new URL('../../web/src/', import.meta.url));
/** Written by tools, not by hand: the generated layout and the wasm bindings. */
const EXEMPT = ['generated/', 'wasm/pkg/'];

function sources(dir: string): string[] {
  return readdirSync(dir).flatMap((name) => {
    const path = join(dir, name);
    if (EXEMPT.some((e) => relative(SRC, path).replaceAll('\\', '/').startsWith(e.slice(0, -1)))) return [];
    return statSync(path).isDirectory() ? sources(path) : /\.(ts|js|mjs)$/.test(name) ? [path] : [];
  });
}

/** The strides, and every offset and length of the model input and the pose big enough
 * not to be a small count (6 sensors, 15 pairs...). */
function layoutNumbers(): Set<number> {
  const out = new Set<number>([FRAME.stride, MODEL_INPUT.stride, POSE.stride, FRAME.stride + POSE.stride]);
  const rot = POSE.fields.pose_local_wxyz.len;
  const root = POSE.fields.root_pos_m.len;
  // The pose's rotations, and with the root after them (with a time after those it is
  // 100, too common a number to forbid: SPELLED catches how it was written).
  for (const n of [rot, rot + root]) out.add(n);
  // The model input's and the pose's offsets and lengths (the frame's own offsets, 88 to
  // 196 today, are left out: they collide with ordinary numbers such as 175 cm).
  for (const table of [MODEL_INPUT, POSE]) {
    for (const f of Object.values(table.fields) as { offset: number; len: number }[]) {
      for (const n of [f.offset, f.len, f.offset + f.len]) if (n >= 50) out.add(n);
    }
  }
  return out;
}

/** Spelled-out sizes: `24 * 4` (joints × quaternion), `96 + 3 + 2`, `96 + 3 + 1`, ... */
const SPELLED = new RegExp(
  [
    `\\b${JOINTS.length}\\s*\\*\\s*4\\b`,
    `\\b4\\s*\\*\\s*${JOINTS.length}\\b`,
    `\\b${POSE.fields.pose_local_wxyz.len}\\s*\\+\\s*\\d`,
  ].join('|'),
);

/** `file:line: text` of every line with a hand-written layout size. */
export function layoutLiterals(files: string[]): string[] {
  const numbers = layoutNumbers();
  const bare = new RegExp(`(?<![\\w.#-])(${[...numbers].join('|')})(?![\\w.])`);
  const hits: string[] = [];
  for (const file of files) {
    readFileSync(file, 'utf8')
      .split('\n')
      .forEach((line, i) => {
        if (bare.test(line) || SPELLED.test(line)) hits.push(`${relative(SRC, file)}:${i + 1}: ${line.trim()}`);
      });
  }
  return hits;
}

describe('frame layout literals', () => {
  it('web/src writes no frame size by hand (the generated layout is the only source)', () => {
    const files = sources(SRC);
    expect(files.length).toBeGreaterThan(50);
    expect(layoutLiterals(files)).toEqual([]);
  });

  it('would catch the sizes as they used to be written', () => {
    const dir = fileURLToPath(new URL('../../.cache/layout-literals/', import.meta.url));
    return import('node:fs').then(({ mkdirSync, writeFileSync }) => {
      mkdirSync(dir, { recursive: true });
      const probe = join(dir, 'probe.ts');
      const rot = POSE.fields.pose_local_wxyz.len;
      writeFileSync(
        probe,
        [
          `const INPUT_LEN = ${MODEL_INPUT.stride};`,
          `export const POSE_STEP_FLOATS = ${rot} + 3 + 2;`,
          `['pose', ${JOINTS.length} * 4],`,
          `const frame = new Float32Array(${FRAME.stride});`,
          'const fine = 100; // a percentage',
        ].join('\n'),
      );
      const hits = layoutLiterals([probe]);
      expect(hits).toHaveLength(4);
    });
  });
});
