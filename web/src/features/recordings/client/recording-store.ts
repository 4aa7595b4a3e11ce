// The session library in IndexedDB. A capture is written as it happens, in small chunks
// (every half second: the notifications as received and the frames computed), each in
// its own transaction, so a crash, a reload or a closed tab loses at most the chunk in
// flight. A session still marked `recording` whose tab no longer holds its Web Lock is
// an orphan: the app offers to recover it. An import is written the same way under the
// same lock, marked `importing`: never offered for recovery, and rolled back (deleted)
// when its tab went away before it finished.
import type { PackedRawRecords } from '../../live-capture/shared/raw-stream';
import type { RecordingManifest } from '../shared/recording-file';

const DB_NAME = 'uip-recordings';
const DB_VERSION = 1;

/** What the library knows of a session without reading its chunks. */
export interface SessionEntry {
  id: string;
  name: string;
  createdMs: number;
  /** `recording` while captured (or left so by a crash), `importing` while an imported
   * file's chunks are written, then `done`. */
  state: 'recording' | 'importing' | 'done';
  /** The manifest so far (its `raw`/`frames` counts and checksums are filled in on export). */
  manifest: Omit<RecordingManifest, 'raw' | 'frames'> & { frames: Pick<RecordingManifest['frames'], 'layout'> };
  chunks: number;
  notifications: number;
  frameCount: number;
  bytes: number;
  /** Time of the last stored notification, µs on the recording clock. */
  lastUs: number;
}

export interface StoredChunk {
  id: string;
  seq: number;
  raw: PackedRawRecords;
  frames: Float32Array;
}

const lockName = (id: string) => `uip-recording-${id}`;

function request<T>(r: IDBRequest<T>): Promise<T> {
  return new Promise((resolve, reject) => {
    r.onsuccess = () => resolve(r.result);
    r.onerror = () => reject(r.error);
  });
}

function done(tx: IDBTransaction): Promise<void> {
  return new Promise((resolve, reject) => {
    tx.oncomplete = () => resolve();
    tx.onerror = () => reject(tx.error);
    tx.onabort = () => reject(tx.error ?? new DOMException('transaction aborted', 'AbortError'));
  });
}

export class RecordingStore {
  readonly #db: Promise<IDBDatabase>;

  constructor(name = DB_NAME) {
    this.#db = new Promise((resolve, reject) => {
      const open = indexedDB.open(name, DB_VERSION);
      open.onupgradeneeded = () => {
        const db = open.result;
        db.createObjectStore('sessions', { keyPath: 'id' });
        db.createObjectStore('chunks', { keyPath: ['id', 'seq'] });
      };
      open.onsuccess = () => resolve(open.result);
      open.onerror = () => reject(open.error);
      open.onblocked = () => reject(new Error('recordings: the library is open in an older version of the app (close other tabs)'));
    });
  }

  async list(): Promise<SessionEntry[]> {
    const db = await this.#db;
    const all = await request(db.transaction('sessions').objectStore('sessions').getAll() as IDBRequest<SessionEntry[]>);
    return all.sort((a, b) => b.createdMs - a.createdMs);
  }

  async get(id: string): Promise<SessionEntry | undefined> {
    const db = await this.#db;
    return request(db.transaction('sessions').objectStore('sessions').get(id) as IDBRequest<SessionEntry | undefined>);
  }

  /** Writes the session entry (a new session, or changed fields of one). */
  async put(entry: SessionEntry): Promise<void> {
    const db = await this.#db;
    const tx = db.transaction('sessions', 'readwrite');
    tx.objectStore('sessions').put(entry);
    await done(tx);
  }

  /** Appends a chunk and the entry's new totals in one transaction (both or neither). */
  async append(entry: SessionEntry, chunk: StoredChunk): Promise<void> {
    const db = await this.#db;
    const tx = db.transaction(['sessions', 'chunks'], 'readwrite', { durability: 'strict' });
    tx.objectStore('chunks').put(chunk);
    tx.objectStore('sessions').put(entry);
    await done(tx);
  }

  /** Every chunk of a session, in order. */
  async chunks(id: string): Promise<StoredChunk[]> {
    const db = await this.#db;
    const range = IDBKeyRange.bound([id, 0], [id, Number.MAX_SAFE_INTEGER]);
    return request(db.transaction('chunks').objectStore('chunks').getAll(range) as IDBRequest<StoredChunk[]>);
  }

  async rename(id: string, name: string): Promise<void> {
    const entry = await this.get(id);
    if (!entry) throw new Error(`recordings: no session ${id}`);
    await this.put({ ...entry, name, manifest: { ...entry.manifest, name } });
  }

  async delete(id: string): Promise<void> {
    const db = await this.#db;
    const tx = db.transaction(['sessions', 'chunks'], 'readwrite');
    tx.objectStore('sessions').delete(id);
    tx.objectStore('chunks').delete(IDBKeyRange.bound([id, 0], [id, Number.MAX_SAFE_INTEGER]));
    await done(tx);
  }

  /** Takes the session's Web Lock and holds it until `release` resolves: while held,
   * other tabs (and this one after a reload) see the session as live, not orphaned.
   * Resolves once the lock is held, so nothing is written for the session before. */
  holdLock(id: string, release: Promise<void>): Promise<void> {
    const locks = navigator.locks;
    if (!locks) return Promise.resolve();
    return new Promise<void>((held, failed) => {
      locks.request(lockName(id), () => (held(), release)).catch(failed);
    });
  }

  /** Runs `fn` holding the session's lock if no tab holds it; answers false (and does
   * not run it) when one does: the session is live in another tab. */
  async #ifUnlocked(id: string, fn: () => Promise<void>): Promise<boolean> {
    const locks = navigator.locks;
    if (!locks) return fn().then(() => true);
    return locks.request(lockName(id), { ifAvailable: true }, async (lock) => {
      if (!lock) return false;
      await fn();
      return true;
    });
  }

  /** Sessions left `recording` by a tab that is gone (crash, reload, closed). Imports
   * are never among them. */
  async orphans(): Promise<SessionEntry[]> {
    const recording = (await this.list()).filter((s) => s.state === 'recording');
    if (recording.length === 0) return [];
    const held = new Set(((await navigator.locks?.query())?.held ?? []).map((l) => l.name));
    return recording.filter((s) => !held.has(lockName(s.id)));
  }

  /** Deletes imports whose tab went away before they finished (their lock is free);
   * returns how many. */
  async rollBackImports(): Promise<number> {
    let n = 0;
    for (const s of (await this.list()).filter((e) => e.state === 'importing')) {
      if (await this.#ifUnlocked(s.id, () => this.delete(s.id))) n++;
    }
    return n;
  }

  /** Marks an orphan as a finished, recovered session (everything stored is kept).
   * Refuses a session another tab holds (it is not an orphan after all). */
  async recover(id: string): Promise<SessionEntry> {
    let recovered: SessionEntry | undefined;
    const free = await this.#ifUnlocked(id, async () => {
      const entry = await this.get(id);
      if (!entry) throw new Error(`recordings: no session ${id}`);
      if (entry.state !== 'recording') throw new Error(`recordings: session ${id} is not an interrupted recording`);
      recovered = { ...entry, state: 'done', manifest: { ...entry.manifest, recovered: true, duration_s: entry.lastUs / 1e6 } };
      await this.put(recovered);
    });
    if (!free || !recovered) throw new Error('recordings: this recording is still being written by another tab');
    return recovered;
  }

  /** Deletes an orphan, unless another tab holds it after all. */
  async discard(id: string): Promise<void> {
    const free = await this.#ifUnlocked(id, async () => {
      const entry = await this.get(id);
      if (entry && entry.state !== 'recording') throw new Error(`recordings: session ${id} is not an interrupted recording`);
      await this.delete(id);
    });
    if (!free) throw new Error('recordings: this recording is still being written by another tab');
  }
}

/** How much the origin may still store, bytes (undefined: the browser does not say). */
export async function storageLeft(): Promise<number | undefined> {
  const e = await navigator.storage?.estimate?.();
  if (!e || e.quota === undefined || e.usage === undefined) return undefined;
  return e.quota - e.usage;
}
