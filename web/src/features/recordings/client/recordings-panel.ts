// The recordings panel: record / stop, the recovery offer for a capture cut short, the
// session library (rename, delete, export, share, replay, re-process), import by file
// picker or drag and drop, and a read-only recording opened from `?session=<url>`.
// A thin DOM layer: the work is in Recorder, Library, exports and reprocess.
import { h, setText } from '../../../commons/dom';
import { t } from '../../../i18n';
import type { CaptureSession } from '../../live-capture/client/capture-session';
import { timeOffset, type FrameLayout, type OpenOptions } from '../../live-capture/shared/pipeline-config';
import type { FramesEvent } from '../../live-capture/client/capture-session';
import { pelvisRestOf } from '../shared/legacy-names';
import { hasPose, poseFrames } from '../shared/pose-frames';
import { checkSessionManifest, RECORDING_EXTENSION, RECORDING_LIMITS, RecordingFileError, RecordingLimitError } from '../shared/recording-file';
import { fetchBounded, gunzipBounded } from './bounded-read';
import { PoseCompareView } from './pose-compare';
import { EXPORT_FORMATS, exportRecording, download, share, type ExportFormat } from './exports';
import type { Library, LoadedRecording } from './library';
import type { Recorder } from './recorder';
import type { SessionEntry } from './recording-store';
import { compareFrames, reprocess, type ReprocessBridge } from './reprocess';

export interface RecordingsPanelDeps {
  session: CaptureSession;
  recorder: Recorder;
  library: Library;
  /** A bridge of its own for re-processing (the live session keeps its core). */
  reprocessBridge: () => ReprocessBridge;
  /** How re-processing opens its core (the current pose model). */
  reprocessOpen?: OpenOptions;
  avatarUrl: string;
  /** Where replayed frames go (the signal plot). */
  showFrames: (e: FramesEvent) => void;
}

const seconds = (s: number) => `${s.toFixed(1)} s`;
const errorText = (e: unknown) => (e instanceof Error ? e.message : String(e));

export class RecordingsPanel {
  readonly el: HTMLElement;
  readonly #d: RecordingsPanelDeps;
  readonly #record: HTMLButtonElement;
  readonly #stop: HTMLButtonElement;
  readonly #status: HTMLParagraphElement;
  readonly #warning: HTMLParagraphElement;
  readonly #error: HTMLParagraphElement;
  readonly #recover: HTMLDivElement;
  readonly #list: HTMLUListElement;
  readonly #file: HTMLInputElement;
  readonly #player: HTMLDivElement;
  readonly #compare: HTMLDivElement;
  #poseCompare: PoseCompareView | undefined;
  /** A recording opened read-only (from a URL), shown above the library. */
  #readOnly: LoadedRecording | undefined;
  #playing: { stop(): void } | undefined;
  /** The re-processing running now. */
  #reprocessing: AbortController | undefined;

  constructor(deps: RecordingsPanelDeps) {
    this.#d = deps;
    this.#record = h('button', { type: 'button', id: 'rec-start', onclick: () => void this.#start() }, t('rec-start'));
    this.#stop = h('button', { type: 'button', id: 'rec-stop', disabled: true, onclick: () => void this.#stopRecording() }, t('rec-stop'));
    this.#status = h('p', { class: 'rec-status', 'data-testid': 'rec-status', 'aria-live': 'polite' }, t('rec-idle'));
    this.#warning = h('p', { class: 'warning', role: 'alert', 'data-testid': 'rec-warning', hidden: true });
    this.#error = h('p', { class: 'error', role: 'alert', 'data-testid': 'rec-error', hidden: true });
    this.#recover = h('div', { class: 'notice', 'data-testid': 'rec-recover', hidden: true });
    this.#list = h('ul', { class: 'rec-list', 'data-testid': 'rec-list' });
    this.#player = h('div', { class: 'rec-player', 'data-testid': 'rec-player', hidden: true });
    this.#compare = h('div', { class: 'rec-compare', 'data-testid': 'rec-compare', hidden: true });
    this.#file = h('input', {
      type: 'file',
      id: 'rec-import-file',
      accept: `${RECORDING_EXTENSION},application/zip`,
      hidden: true,
      onchange: () => {
        const files = [...(this.#file.files ?? [])];
        this.#file.value = '';
        void this.#importFiles(files);
      },
    });
    const importButton = h('button', { type: 'button', id: 'rec-import', onclick: () => this.#file.click() }, t('rec-import'));
    this.el = h(
      'section',
      { class: 'panel recordings', 'aria-labelledby': 'rec-heading', 'data-testid': 'recordings' },
      h('h2', { id: 'rec-heading' }, t('rec-heading')),
      this.#recover,
      h('div', { class: 'button-row' }, this.#record, this.#stop, importButton, this.#file),
      h('p', { class: 'hint' }, t('rec-hint')),
      this.#status,
      this.#warning,
      this.#error,
      this.#list,
      this.#player,
      this.#compare,
    );
    this.el.addEventListener('dragover', (e) => {
      e.preventDefault();
      this.el.classList.add('drop');
    });
    this.el.addEventListener('dragleave', () => this.el.classList.remove('drop'));
    this.el.addEventListener('drop', (e) => {
      e.preventDefault();
      this.el.classList.remove('drop');
      void this.#importFiles([...(e.dataTransfer?.files ?? [])]);
    });
    deps.recorder.progress.on((entry) => {
      if (entry.state === 'recording') setText(this.#status, t('rec-recording', { duration: seconds(entry.lastUs / 1e6) }));
      this.#status.dataset.duration = String(entry.lastUs / 1e6);
    });
    deps.recorder.warnings.on((w) => this.#showWarning(w.message));
    deps.recorder.stopped.on(() => void this.#afterStop());
  }

  /** Runs once at start: rolls back imports a closed tab left unfinished, offers to
   * recover orphans, lists the library, opens `?session=`. */
  async init(sessionUrl?: string): Promise<void> {
    await this.#d.library.store.rollBackImports().catch((e: unknown) => this.#showError(errorText(e)));
    await this.refresh();
    await this.#offerRecovery();
    if (sessionUrl) await this.openUrl(sessionUrl);
  }

  /** The source changed: recording needs one running. */
  setSourceRunning(running: boolean): void {
    this.#record.disabled = !running || !!this.#d.recorder.recording;
    if (!running && this.#d.recorder.recording) void this.#stopRecording();
  }

  async refresh(): Promise<void> {
    const sessions = (await this.#d.library.store.list()).filter((s) => s.state === 'done');
    const rows: HTMLElement[] = [];
    if (this.#readOnly) rows.push(this.#row(this.#readOnly, undefined));
    for (const s of sessions) rows.push(this.#row(undefined, s));
    if (rows.length === 0) rows.push(h('li', { class: 'hint' }, t('rec-empty')));
    this.#list.replaceChildren(...rows);
  }

  /** Opens a recording from a link, read-only: within the file limits (size checked as
   * it arrives), timed out when the link stalls, with progress and a Cancel button. */
  async openUrl(url: string): Promise<void> {
    const controller = new AbortController();
    const mb = (n: number) => `${(n / 1e6).toFixed(1)} MB`;
    const progress = h('span', { 'data-testid': 'rec-url-progress' }, t('rec-opening-url', { url, loaded: mb(0) }));
    const cancel = h('button', { type: 'button', id: 'rec-url-cancel', onclick: () => controller.abort(new DOMException('cancelled', 'AbortError')) }, t('rec-cancel'));
    this.#status.dataset.state = 'opening';
    this.#status.replaceChildren(progress, ' ', cancel);
    try {
      const bytes = await fetchBounded(url, {
        signal: controller.signal,
        onProgress: (loaded, total) =>
          setText(progress, total ? t('rec-opening-url-of', { url, loaded: mb(loaded), total: mb(total), percent: Math.round((100 * loaded) / total) }) : t('rec-opening-url', { url, loaded: mb(loaded) })),
      });
      const file = await gunzipBounded(bytes, { signal: controller.signal });
      this.#readOnly = { ...(await this.#d.library.open(file, controller.signal)), readOnly: true };
      await this.refresh();
    } catch (e) {
      if (controller.signal.aborted && (e as Error)?.name === 'AbortError') this.#showError(t('rec-open-url-cancelled', { url }));
      else this.#showError(t('rec-open-url-failed', { url, error: errorText(e) }));
    } finally {
      this.#status.dataset.state = 'idle';
      setText(this.#status, t('rec-idle'));
    }
  }

  async #start(): Promise<void> {
    this.#showError(undefined);
    try {
      await this.#d.recorder.start(this.#d.session);
      this.#record.disabled = true;
      this.#stop.disabled = false;
      this.#status.dataset.state = 'recording';
      setText(this.#status, t('rec-recording', { duration: seconds(0) }));
    } catch (e) {
      this.#showError(errorText(e));
    }
  }

  async #stopRecording(): Promise<void> {
    const entry = await this.#d.recorder.stop();
    await this.#afterStop(entry);
  }

  async #afterStop(entry?: SessionEntry): Promise<void> {
    this.#record.disabled = !this.#d.session.kind;
    this.#stop.disabled = true;
    this.#status.dataset.state = 'idle';
    setText(this.#status, entry ? t('rec-saved', { name: entry.name, duration: seconds(entry.lastUs / 1e6) }) : t('rec-idle'));
    await this.refresh();
  }

  async #offerRecovery(): Promise<void> {
    const orphans = await this.#d.library.store.orphans();
    const orphan = orphans[0];
    if (!orphan) {
      this.#recover.hidden = true;
      return;
    }
    this.#recover.dataset.id = orphan.id;
    this.#recover.replaceChildren(
      h('p', { class: 'notice-title' }, t('rec-recover-title')),
      h('p', {}, t('rec-recover-body', { name: orphan.name, duration: seconds(orphan.lastUs / 1e6) })),
      h(
        'div',
        { class: 'button-row' },
        h('button', { type: 'button', id: 'rec-recover-yes', onclick: () => void this.#resolveOrphan(orphan.id, true) }, t('rec-recover-yes')),
        h('button', { type: 'button', id: 'rec-recover-no', onclick: () => void this.#resolveOrphan(orphan.id, false) }, t('rec-recover-no')),
      ),
    );
    this.#recover.hidden = false;
  }

  async #resolveOrphan(id: string, keep: boolean): Promise<void> {
    try {
      if (keep) await this.#d.library.store.recover(id);
      else await this.#d.library.store.discard(id);
    } catch (e) {
      this.#showError(errorText(e));
    }
    await this.refresh();
    await this.#offerRecovery();
  }

  async #importFiles(files: File[]): Promise<void> {
    this.#showError(undefined);
    const problems: string[] = [];
    for (const f of files) {
      try {
        // Refused before a byte is read when the file is over the limit.
        if (f.size > RECORDING_LIMITS.fileBytes) {
          throw new RecordingLimitError('fileBytes', `the file is ${Math.round(f.size / 2 ** 20)} MiB, over the limit of ${RECORDING_LIMITS.fileBytes / 2 ** 20} MiB`, 'file');
        }
        const bytes = await gunzipBounded(new Uint8Array(await f.arrayBuffer()));
        await this.#d.library.import(bytes);
      } catch (e) {
        problems.push(t('rec-import-failed', { file: f.name, error: errorText(e) }));
      }
    }
    if (problems.length) this.#showError(problems.join(' '));
    await this.refresh();
  }

  #row(readOnly: LoadedRecording | undefined, entry: SessionEntry | undefined): HTMLLIElement {
    const name = readOnly?.manifest.name ?? entry!.name;
    const duration = readOnly ? readOnly.manifest.duration_s : entry!.lastUs / 1e6;
    const load = async () => readOnly ?? (await this.#d.library.load(entry!.id));
    const guard = (fn: () => Promise<unknown>) => () =>
      void fn().catch((e: unknown) => this.#showError(t('rec-action-failed', { name, error: errorText(e) })));
    const format = h(
      'select',
      { class: 'rec-format', 'aria-label': t('rec-export-format') },
      ...EXPORT_FORMATS.map((f) => h('option', { value: f }, t(`rec-format-${f}`))),
    );
    const nameEl = h('span', { class: 'rec-name', 'data-testid': 'rec-name' }, name);
    const li = h(
      'li',
      { 'data-id': entry?.id ?? 'read-only', 'data-duration': duration, 'data-recovered': String(!!(readOnly ?? entry)!.manifest.recovered) },
      h(
        'div',
        { class: 'rec-title' },
        nameEl,
        ' ',
        h('span', { class: 'rec-meta' }, [seconds(duration), entry?.manifest.recovered ? t('rec-recovered') : '', readOnly ? t('rec-read-only') : ''].filter(Boolean).join(' · ')),
      ),
      h(
        'div',
        { class: 'button-row' },
        h('button', { type: 'button', class: 'rec-replay', onclick: guard(async () => this.#replay(await load())) }, t('rec-replay')),
        h('button', { type: 'button', class: 'rec-reprocess', onclick: guard(async () => this.#reprocess(await load())) }, t('rec-reprocess')),
        format,
        h(
          'button',
          { type: 'button', class: 'rec-export', onclick: guard(async () => download(await exportRecording(await load(), format.value as ExportFormat, this.#d.library, this.#d.avatarUrl))) },
          t('rec-export'),
        ),
        h('button', { type: 'button', class: 'rec-share', onclick: guard(async () => share(await exportRecording(await load(), 'uiprec', this.#d.library, this.#d.avatarUrl))) }, t('rec-share')),
        entry
          ? h(
              'button',
              {
                type: 'button',
                class: 'rec-rename',
                onclick: guard(async () => {
                  const next = prompt(t('rec-rename-prompt'), entry.name);
                  if (next && next.trim()) await this.#d.library.store.rename(entry.id, next.trim());
                  await this.refresh();
                }),
              },
              t('rec-rename'),
            )
          : '',
        entry
          ? h(
              'button',
              {
                type: 'button',
                class: 'rec-delete',
                onclick: guard(async () => {
                  if (!confirm(t('rec-delete-confirm', { name: entry.name }))) return;
                  await this.#d.library.store.delete(entry.id);
                  await this.refresh();
                }),
              },
              t('rec-delete'),
            )
          : '',
      ),
    );
    return li;
  }

  /** Plays the recorded frames into the signal plot: play / pause, seek, speed. */
  #replay(rec: LoadedRecording): void {
    this.#playing?.stop();
    // What replay reads (layout, frame times) is checked first, as re-processing does.
    checkSessionManifest(rec.manifest);
    const layout = rec.manifest.frames.layout as FrameLayout;
    const stride = layout.stride;
    const count = Math.floor(rec.frames.length / stride);
    for (let i = 0; i < count; i++) {
      if (!Number.isFinite(rec.frames[i * stride + timeOffset(layout)]!)) throw new RecordingFileError(`frame ${i} has no time`, 'frames.f32');
    }
    if (count === 0) throw new Error(t('rec-no-frames'));
    const tOff = timeOffset(layout);
    const t0 = rec.frames[tOff]!;
    const span = rec.frames[(count - 1) * stride + tOff]! - t0;
    let position = 0; // s into the recording
    let speed = 1;
    let playing = true;
    let last = performance.now();
    let shown = -1;
    const seek = h('input', { type: 'range', min: 0, max: span, step: 0.01, value: 0, 'aria-label': t('rec-seek'), class: 'rec-seek' });
    const clock = h('span', { class: 'rec-clock', 'data-testid': 'rec-clock' }, '');
    const play = h('button', { type: 'button', class: 'rec-play' }, t('rec-pause'));
    const speedSelect = h('select', { class: 'rec-speed', 'aria-label': t('rec-speed') }, ...[0.25, 0.5, 1, 2, 4, 8].map((s) => h('option', { value: s, selected: s === 1 }, `${s}×`)));
    let raf = 0;
    const frameAt = (s: number) => {
      let lo = 0;
      let hi = count - 1;
      while (lo < hi) {
        const mid = (lo + hi + 1) >> 1;
        if (rec.frames[mid * stride + tOff]! - t0 <= s) lo = mid;
        else hi = mid - 1;
      }
      return lo;
    };
    const step = (now: number) => {
      if (playing) position = Math.min(span, position + ((now - last) / 1000) * speed);
      last = now;
      const f = frameAt(position);
      if (f > shown) {
        const from = Math.max(shown + 1, f - 600);
        this.#d.showFrames({ frames: rec.frames.subarray(from * stride, (f + 1) * stride), count: f + 1 - from, layout, pelvisRestM: pelvisRestOf(rec.manifest) });
      }
      shown = f;
      seek.value = String(position);
      setText(clock, `${position.toFixed(1)} / ${span.toFixed(1)} s`);
      this.#player.dataset.position = String(position);
      if (position >= span) playing = false;
      play.textContent = playing ? t('rec-pause') : t('rec-play');
      raf = requestAnimationFrame(step);
    };
    play.onclick = () => {
      if (!playing && position >= span) (position = 0), (shown = -1);
      playing = !playing;
    };
    seek.oninput = () => {
      position = Number(seek.value);
      shown = frameAt(position) - 1;
    };
    speedSelect.onchange = () => (speed = Number(speedSelect.value));
    this.#player.replaceChildren(h('p', { class: 'rec-player-title' }, t('rec-replaying', { name: rec.manifest.name })), h('div', { class: 'button-row' }, play, seek, speedSelect, clock));
    this.#player.hidden = false;
    raf = requestAnimationFrame(step);
    this.#playing = { stop: () => cancelAnimationFrame(raf) };
  }

  /** Re-processes a recording beside the recorded frames; Cancel stops it (its worker
   * is stopped), a bad field stops it with the reason. */
  async #reprocess(rec: LoadedRecording): Promise<void> {
    this.#reprocessing?.abort(new DOMException('cancelled', 'AbortError'));
    const controller = new AbortController();
    this.#reprocessing = controller;
    this.#poseCompare?.dispose();
    this.#poseCompare = undefined;
    this.#compare.hidden = false;
    this.#compare.dataset.state = 'running';
    const line = h('span', { 'data-testid': 'rec-reprocess-progress' }, t('rec-reprocessing', { name: rec.manifest.name }));
    const cancel = h('button', { type: 'button', class: 'rec-reprocess-cancel', onclick: () => controller.abort(new DOMException('cancelled', 'AbortError')) }, t('rec-cancel'));
    this.#compare.replaceChildren(line, ' ', cancel);
    let result: Awaited<ReturnType<typeof reprocess>>;
    try {
      result = await reprocess(rec, this.#d.reprocessBridge(), {
        signal: controller.signal,
        open: this.#d.reprocessOpen,
        onProgress: (p) => setText(line, t('rec-reprocessing-progress', { percent: Math.round(p * 100) })),
      });
    } catch (e) {
      if (this.#reprocessing !== controller) return;
      this.#compare.dataset.state = controller.signal.aborted ? 'cancelled' : 'failed';
      setText(this.#compare, controller.signal.aborted ? t('rec-reprocess-cancelled', { name: rec.manifest.name }) : t('rec-reprocess-failed', { name: rec.manifest.name, error: errorText(e) }));
      return;
    } finally {
      if (this.#reprocessing === controller) this.#reprocessing = undefined;
    }
    const diffs = compareFrames(
      { layout: rec.manifest.frames.layout as FrameLayout, frames: rec.frames, offsetMs: rec.manifest.session_offset_ms },
      { layout: result.layout, frames: result.frames, offsetMs: 0 },
    );
    const stride = rec.manifest.frames.layout.stride as number;
    this.#compare.dataset.state = 'done';
    this.#compare.dataset.speed = String(result.speedX);
    this.#compare.dataset.frames = String(result.frameCount);
    this.#compare.replaceChildren(
      h('p', {}, t('rec-reprocessed', { frames: result.frameCount, recorded: rec.frames.length / stride, speed: result.speedX.toFixed(0), core: result.coreKind })),
      result.gapsClamped ? h('p', { class: 'hint', 'data-testid': 'rec-reprocess-clamped' }, t('rec-reprocess-clamped', { gaps: result.gapsClamped, limit: RECORDING_LIMITS.gapS })) : '',
      h(
        'table',
        { class: 'rec-compare-table' },
        h(
          'thead',
          {},
          h(
            'tr',
            {},
            h('th', {}, t('rec-compare-quantity')),
            h('th', {}, t('rec-compare-recorded', { version: rec.manifest.app.version })),
            h('th', {}, t('rec-compare-now')),
            h('th', {}, 'RMS Δ'),
            h('th', {}, 'max |Δ|'),
          ),
        ),
        h(
          'tbody',
          {},
          ...diffs.map((d) =>
            h(
              'tr',
              { 'data-quantity': d.name },
              h('td', {}, d.name),
              h('td', {}, d.meanA.toPrecision(3)),
              h('td', {}, d.meanB.toPrecision(3)),
              h('td', {}, d.rms.toPrecision(3)),
              h('td', {}, d.maxAbs.toPrecision(3)),
            ),
          ),
        ),
      ),
    );
    // The two results on two avatars, side by side, when both carry poses.
    const recordedLayout = rec.manifest.frames.layout as FrameLayout;
    if (hasPose(recordedLayout) && hasPose(result.layout)) {
      try {
        this.#poseCompare = new PoseCompareView(
          [
            { label: t('rec-compare-recorded-pose'), poses: poseFrames(recordedLayout, rec.frames, pelvisRestOf(rec.manifest)), offsetS: -rec.manifest.session_offset_ms / 1000 },
            { label: t('rec-compare-now-pose'), poses: poseFrames(result.layout, result.frames, result.pelvisRestM), offsetS: 0 },
          ],
          this.#d.avatarUrl,
        );
        this.#compare.append(this.#poseCompare.el);
      } catch (e) {
        this.#compare.append(h('p', {}, e instanceof Error ? e.message : String(e)));
      }
    }
  }

  #showWarning(message: string | undefined): void {
    this.#warning.hidden = !message;
    setText(this.#warning, message ?? '');
  }

  #showError(message: string | undefined): void {
    this.#error.hidden = !message;
    setText(this.#error, message ?? '');
  }
}
