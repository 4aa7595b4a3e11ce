// The session library's operations over the store and the worker bridge: load a session
// (its chunks joined), build its `.uiprec` file, import one (checked entry by entry and
// the raw stream parsed by the core, so a damaged file is refused whole and names what is
// wrong), rename, delete, recover. Files are read and written by a worker of their own,
// stopped after each (wasm memory never shrinks: a big or hostile file must not leave
// the live session's worker holding its size).
import type { PipelineBridge } from '../../../client/worker-bridge';
import { concatPacked, type PackedRawRecords } from '../../live-capture/shared/raw-stream';
import { withCurrentNames } from '../shared/legacy-names';
import { readRecordingFile, RecordingFileError, writeRecordingFile, type RecordingManifest } from '../shared/recording-file';
import type { RecordingStore, SessionEntry } from './recording-store';

/** What the library needs of a worker bridge. */
export type FileBridge = Pick<PipelineBridge, 'parseRawStream' | 'encodeRawStream'> & { terminate?(): void };

/** A recording in memory: what replay, re-processing and exports read. */
export interface LoadedRecording {
  manifest: RecordingManifest | SessionEntry['manifest'];
  raw: PackedRawRecords;
  frames: Float32Array;
  /** Opened from a URL or a file without storing it. */
  readOnly?: boolean;
}

/** `rec` with its frames under today's field names (recordings from before the rename). */
function current(rec: LoadedRecording): LoadedRecording {
  const { layout, frames } = withCurrentNames(rec.manifest.frames.layout, rec.frames);
  if (frames === rec.frames && layout === rec.manifest.frames.layout) return rec;
  return { ...rec, manifest: { ...rec.manifest, frames: { ...rec.manifest.frames, layout } }, frames };
}

/** Records per stored chunk when importing (about 5 s of a six-node capture). */
const IMPORT_CHUNK_RECORDS = 2000;

export class Library {
  /** The raw-stream reader and writer: each call in a fresh worker, stopped after it. */
  readonly bridge: Pick<PipelineBridge, 'parseRawStream' | 'encodeRawStream'>;

  /** `newBridge`: starts a worker bridge (one per file read or written). */
  constructor(
    readonly store: RecordingStore,
    newBridge: () => FileBridge,
  ) {
    const once = async <T>(fn: (b: FileBridge) => Promise<T>): Promise<T> => {
      const b = newBridge();
      try {
        return await fn(b);
      } finally {
        b.terminate?.();
      }
    };
    this.bridge = {
      parseRawStream: (signal, file, allowTruncated, maxRecords) => once((b) => b.parseRawStream(signal, file, allowTruncated, maxRecords)),
      encodeRawStream: (signal, records) => once((b) => b.encodeRawStream(signal, records)),
    };
  }

  async load(id: string): Promise<LoadedRecording> {
    const entry = await this.store.get(id);
    if (!entry) throw new Error(`recordings: no session ${id}`);
    const chunks = await this.store.chunks(id);
    const raw = concatPacked(chunks.map((c) => c.raw));
    const frames = new Float32Array(chunks.reduce((n, c) => n + c.frames.length, 0));
    let o = 0;
    for (const c of chunks) (frames.set(c.frames, o), (o += c.frames.length));
    return current({ manifest: entry.manifest, raw, frames });
  }

  /** The `.uiprec` file of a recording. */
  async file(rec: LoadedRecording, signal = new AbortController().signal): Promise<Uint8Array> {
    // The bridge transfers what it encodes: hand it copies, the recording stays usable.
    const copy: PackedRawRecords = {
      bytes: rec.raw.bytes.slice(),
      lengths: rec.raw.lengths.slice(),
      timesUs: rec.raw.timesUs.slice(),
      links: rec.raw.links.slice(),
    };
    const rawStream = await this.bridge.encodeRawStream(signal, copy);
    return writeRecordingFile(rec.manifest, rawStream, rec.frames, rec.raw.lengths.length);
  }

  /** Reads a `.uiprec` file (throws `RecordingFileError` or `RawStreamError` naming the problem). */
  async open(bytes: Uint8Array, signal = new AbortController().signal): Promise<LoadedRecording> {
    const { manifest, rawStream, frames } = readRecordingFile(bytes);
    // The reader stops past the count the manifest gives, before allocating for more.
    const expected = manifest.raw.notifications;
    let raw: PackedRawRecords;
    try {
      raw = await this.bridge.parseRawStream(signal, rawStream, false, expected);
    } catch (e) {
      const why = e instanceof Error ? e.message : String(e);
      if (/more than the \d+ notifications expected/.test(why)) throw new RecordingFileError(`raw.uipraw holds more notifications than the ${expected} the manifest says`, 'raw.uipraw');
      throw e;
    }
    if (raw.lengths.length !== expected) {
      throw new RecordingFileError(`raw.uipraw holds ${raw.lengths.length} notifications, the manifest says ${expected}`, 'raw.uipraw');
    }
    const lastS = raw.timesUs.length ? raw.timesUs[raw.timesUs.length - 1]! / 1e6 : 0;
    if (lastS > manifest.duration_s + 1) {
      throw new RecordingFileError(`raw.uipraw runs ${lastS.toFixed(1)} s, the manifest says duration_s ${manifest.duration_s}`, 'raw.uipraw');
    }
    return current({ manifest, raw, frames });
  }

  /** Opens a file and stores it as a new session of the library (a fresh id). */
  async import(bytes: Uint8Array, signal?: AbortSignal): Promise<SessionEntry> {
    return this.add(await this.open(bytes, signal));
  }

  /** Stores a loaded recording as a new session: marked `importing` and under the
   * session's Web Lock until its last chunk is written, so no tab offers it for recovery
   * and one that went away mid-import is rolled back (`RecordingStore.rollBackImports`). */
  async add(rec: LoadedRecording): Promise<SessionEntry> {
    const id = crypto.randomUUID();
    let release!: () => void;
    await this.store.holdLock(id, new Promise<void>((r) => (release = r)));
    try {
      return await this.#write(id, rec);
    } catch (e) {
      await this.store.delete(id).catch(() => undefined);
      throw e;
    } finally {
      release();
    }
  }

  async #write(id: string, rec: LoadedRecording): Promise<SessionEntry> {
    const { raw: _raw, frames: _frames, ...rest } = rec.manifest as RecordingManifest;
    const stride = rec.manifest.frames.layout.stride as number;
    const entry: SessionEntry = {
      id,
      name: rec.manifest.name,
      createdMs: Date.parse(rec.manifest.created_utc) || Date.now(),
      state: 'done',
      manifest: { ...rest, id, frames: { layout: rec.manifest.frames.layout } },
      chunks: 0,
      notifications: rec.raw.lengths.length,
      frameCount: rec.frames.length / stride,
      bytes: rec.raw.bytes.length + rec.frames.byteLength,
      lastUs: rec.raw.timesUs.length ? rec.raw.timesUs[rec.raw.timesUs.length - 1]! : 0,
    };
    // Frames go with the first chunk; raw records are split so no one chunk is huge.
    const n = rec.raw.lengths.length;
    let byteAt = 0;
    for (let at = 0, seq = 0; at < n || seq === 0; at += IMPORT_CHUNK_RECORDS, seq++) {
      const end = Math.min(n, at + IMPORT_CHUNK_RECORDS);
      const lengths = rec.raw.lengths.slice(at, end);
      const size = lengths.reduce((s, l) => s + l, 0);
      const raw: PackedRawRecords = {
        bytes: rec.raw.bytes.slice(byteAt, byteAt + size),
        lengths,
        timesUs: rec.raw.timesUs.slice(at, end),
        links: rec.raw.links.slice(at, end),
      };
      byteAt += size;
      entry.chunks = seq + 1;
      await this.store.append({ ...entry, state: end >= n ? 'done' : 'importing' }, { id, seq, raw, frames: seq === 0 ? rec.frames : new Float32Array(0) });
    }
    await this.store.put(entry);
    return entry;
  }
}
