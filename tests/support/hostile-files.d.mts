// Types of hostile-files.mjs for the TypeScript suites.
export interface DeflatedEntry {
  deflated: Uint8Array;
  size: number;
  crc: number;
}
export type ZipEntryInput = { name: string; data?: Uint8Array; method?: number; size?: number; crc?: number } | ({ name: string } & DeflatedEntry);
// eslint-disable-next-line @typescript-eslint/no-explicit-any
export type Manifest = any;
export interface RecordingParts {
  manifest: Manifest;
  raw: Uint8Array;
  frames: Uint8Array;
}
export const FIXTURE: Uint8Array;
export function unzip(zip: Uint8Array): Record<string, Uint8Array>;
export function zip(entries: ZipEntryInput[]): Uint8Array;
export function zerosDeflated(bytes: number): DeflatedEntry;
export function gzipBomb(bytes: number): Uint8Array;
export function fixtureParts(): RecordingParts;
export function recording(parts: RecordingParts, opts?: { fixCounts?: boolean; extra?: ZipEntryInput[] }): Uint8Array;
export function rawStream(n: number, dtUs?: number, length?: number): Uint8Array;
export function freezeFile(): Uint8Array;
export function gapFile(): Uint8Array;
