// scripts/gen-layout.mjs: the generated module is what the core says (every field, in
// order), and a layout the app could not read right stops the build with the field at
// fault rather than reaching the live app.
import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { OUT, coreLayoutJson, parseLayout, renderLayout } from '../../scripts/gen-layout.mjs';
import { FRAME, LAYOUT_JSON, POSE } from '../../web/src/generated/layout';

const edited = (edit: (l: { frame: { stride: number; fields: { name: string; offset: number; len: number }[] }; [k: string]: unknown }) => void) => {
  const l = JSON.parse(LAYOUT_JSON);
  edit(l);
  return () => parseLayout(JSON.stringify(l));
};

describe('gen-layout', () => {
  it('writes the wasm build’s layout, field by field, marked as generated', async () => {
    const json = await coreLayoutJson();
    expect(json).toBe(LAYOUT_JSON);
    const text = readFileSync(OUT, 'utf8');
    expect(text).toBe(renderLayout(json));
    expect(text.slice(0, 200)).toMatch(/^\/\/ GENERATED [\s\S]*do not edit/);
    const raw = JSON.parse(json);
    expect(Object.keys(FRAME.fields)).toEqual(raw.frame.fields.map((f: { name: string }) => f.name));
    expect(POSE.stride).toBe(raw.pose.stride);
  });

  it('refuses layouts the app could not read right, naming the field', () => {
    /** The frame with field `name` one value longer, the fields after it and the stride moved on. */
    const longer = (name: string) =>
      edited((l) => {
        const i = l.frame.fields.findIndex((f) => f.name === name);
        l.frame.fields[i]!.len += 1;
        delete (l.frame.fields[i] as { shape?: number[] }).shape; // what a shape would say is checked below
        for (const f of l.frame.fields.slice(i + 1)) f.offset += 1;
        l.frame.stride += 1;
      });
    // One more orientation value: not four per sensor any more.
    expect(longer('ori_world_wxyz')).toThrow(/frame.ori_world_wxyz has 25 values, not a whole number per sensor/);
    // A gap, an overlap, a stride that does not add up.
    expect(edited((l) => (l.frame.fields[2]!.offset += 1))).toThrow(/frame.ori_world_wxyz starts at .* end at/);
    expect(edited((l) => (l.frame.stride += 1))).toThrow(/frame: the fields end at .* the stride is/);
    // The frame's model input longer than the model input layout.
    expect(longer('model_input')).toThrow(/frame.model_input has length .* the model input layout/);
    expect(edited((l) => delete l.joints)).toThrow(/joints is not a list/);
    // A shape that does not hold the field's values.
    expect(edited((l) => ((l.frame.fields[2] as { shape?: number[] }).shape = [6, 3]))).toThrow(/frame.ori_world_wxyz has shape \[6,3\], not 24 values/);
  });
});
