// Types of scripts/gen-layout.mjs for the TypeScript that imports it (tests/ts).
export const OUT: string;
export function parseLayout(json: string): unknown;
export function renderLayout(json: string): string;
export function coreLayoutJson(): Promise<string>;
export function generate(): Promise<string>;
