// Reading a recording from where it comes (a link, a `.gz`) within the same limits as
// the file itself: a size cap checked as the bytes arrive (and against Content-Length
// before any), a stall timeout, progress, and cancelling by an AbortSignal.
import { RECORDING_LIMITS, RecordingLimitError } from '../shared/recording-file';

/** A download that stopped: no answer, or no bytes for `stallMs`. */
export class LinkTimeoutError extends Error {
  constructor(readonly stallMs: number) {
    super(`no data for ${Math.round(stallMs / 1000)} s (the link timed out)`);
    this.name = 'LinkTimeoutError';
  }
}

export interface BoundedReadOptions {
  signal?: AbortSignal;
  /** Most bytes to take (default: the recording file limit). */
  maxBytes?: number;
  /** Give up when nothing arrives for this long, ms (default 15 s). */
  stallMs?: number;
  /** Bytes so far, and the total when known. */
  onProgress?: (loaded: number, total: number | undefined) => void;
}

/** `bytes`: how much there is (declared), or undefined when reading stopped at the cap. */
const tooBig = (what: string, max: number, bytes?: number) =>
  new RecordingLimitError('fileBytes', `${what} is over the limit of ${Math.round(max / 2 ** 20)} MiB${bytes === undefined ? '' : ` (${Math.round(bytes / 2 ** 20)} MiB)`}`, 'file');

/** Reads a stream to its end into one buffer, refusing more than `maxBytes` (stops
 * reading at once, so no more than that is ever held). */
async function readCapped(stream: ReadableStream<Uint8Array>, what: string, o: BoundedReadOptions, total?: number): Promise<Uint8Array> {
  const max = o.maxBytes ?? RECORDING_LIMITS.fileBytes;
  const stallMs = o.stallMs ?? 15_000;
  const reader = stream.getReader();
  const parts: Uint8Array[] = [];
  let loaded = 0;
  const onAbort = () => void reader.cancel(o.signal?.reason).catch(() => undefined);
  o.signal?.addEventListener('abort', onAbort, { once: true });
  try {
    for (;;) {
      o.signal?.throwIfAborted();
      let timer: ReturnType<typeof setTimeout> | undefined;
      const stalled = new Promise<never>((_, reject) => (timer = setTimeout(() => reject(new LinkTimeoutError(stallMs)), stallMs)));
      const next = await Promise.race([reader.read(), stalled]).finally(() => clearTimeout(timer));
      o.signal?.throwIfAborted();
      if (next.done) break;
      loaded += next.value.length;
      if (loaded > max) throw tooBig(what, max);
      parts.push(next.value);
      o.onProgress?.(loaded, total);
    }
  } catch (e) {
    void reader.cancel().catch(() => undefined);
    throw e;
  } finally {
    o.signal?.removeEventListener('abort', onAbort);
  }
  const out = new Uint8Array(loaded);
  let at = 0;
  for (const p of parts) (out.set(p, at), (at += p.length));
  return out;
}

/** Fetches `url` within the limits: a timeout for the answer and for each stretch of
 * the body, the size cap (Content-Length checked first), progress, cancel. */
export async function fetchBounded(url: string, o: BoundedReadOptions = {}): Promise<Uint8Array> {
  const stallMs = o.stallMs ?? 15_000;
  const max = o.maxBytes ?? RECORDING_LIMITS.fileBytes;
  const controller = new AbortController();
  const cancel = () => controller.abort(o.signal?.reason);
  o.signal?.addEventListener('abort', cancel, { once: true });
  const timer = setTimeout(() => controller.abort(new LinkTimeoutError(stallMs)), stallMs);
  try {
    let res: Response;
    try {
      res = await fetch(url, { mode: 'cors', signal: controller.signal });
    } catch (e) {
      throw controller.signal.aborted ? controller.signal.reason : e;
    } finally {
      clearTimeout(timer);
    }
    if (!res.ok) throw new Error(`HTTP ${res.status}`);
    const length = Number(res.headers.get('content-length') ?? NaN);
    const total = Number.isFinite(length) ? length : undefined;
    if (total !== undefined && total > max) {
      void res.body?.cancel().catch(() => undefined);
      throw tooBig('the file', max, total);
    }
    if (!res.body) return new Uint8Array(0);
    return await readCapped(res.body, 'the file', { ...o, signal: controller.signal, stallMs, maxBytes: max }, total);
  } catch (e) {
    throw controller.signal.aborted && controller.signal.reason ? controller.signal.reason : e;
  } finally {
    o.signal?.removeEventListener('abort', cancel);
  }
}

/** A `.gz` inflated (streaming, by the browser's DecompressionStream) and stopped as soon
 * as it passes the size cap or inflates more than `RECORDING_LIMITS.deflateRatio` times
 * its size (a gzip bomb); anything else is returned as it is. */
export async function gunzipBounded(bytes: Uint8Array, o: BoundedReadOptions = {}): Promise<Uint8Array> {
  if (bytes[0] !== 0x1f || bytes[1] !== 0x8b) return bytes;
  const byRatio = Math.max(2 ** 20, bytes.length * RECORDING_LIMITS.deflateRatio);
  const max = Math.min(o.maxBytes ?? RECORDING_LIMITS.fileBytes, byRatio);
  const stream = new Blob([bytes as BlobPart]).stream().pipeThrough(new DecompressionStream('gzip'));
  try {
    return await readCapped(stream, 'the inflated .gz file', { ...o, maxBytes: max });
  } catch (e) {
    if (e instanceof RecordingLimitError && max === byRatio) {
      throw new RecordingLimitError('deflateRatio', `the .gz file inflates more than ${RECORDING_LIMITS.deflateRatio}-fold (a gzip bomb?)`, 'file');
    }
    throw e;
  }
}
