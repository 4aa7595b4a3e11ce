// Vitest global setup: regenerates web/src/generated/layout.ts from the wasm build the
// tests load, so no test runs against a layout older than the core.
import { generate } from '../../scripts/gen-layout.mjs';

export default async function setup(): Promise<void> {
  await generate();
}
