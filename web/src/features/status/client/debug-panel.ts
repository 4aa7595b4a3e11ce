// Debug figures of the running session: packet -> pose latency, worker time per frame,
// model frames missing, and the avatar's draw rate. Refreshed twice a second.
import { h, setText } from '../../../commons/dom';
import { t } from '../../../i18n';
import type { CaptureSession } from '../../live-capture/client/capture-session';

const fmt = (v: number, digits = 1) => (Number.isFinite(v) ? v.toFixed(digits) : t('status-no-data'));

export class DebugPanel {
  readonly el: HTMLElement;
  readonly #rows: Record<'latency' | 'core' | 'model' | 'frames' | 'fps', HTMLElement>;
  #timer: ReturnType<typeof setInterval> | undefined;

  constructor() {
    const dd = (key: string) => h('dd', { 'data-testid': `debug-${key}` }, t('status-no-data'));
    this.#rows = { latency: dd('latency'), core: dd('core'), model: dd('model'), frames: dd('frames'), fps: dd('fps') };
    this.el = h(
      'details',
      { class: 'panel debug' },
      h('summary', {}, t('debug-heading')),
      h(
        'dl',
        {},
        h('dt', {}, t('debug-latency')),
        this.#rows.latency,
        h('dt', {}, t('debug-core')),
        this.#rows.core,
        h('dt', {}, t('debug-model')),
        this.#rows.model,
        h('dt', {}, t('debug-frames')),
        this.#rows.frames,
        h('dt', {}, t('debug-fps')),
        this.#rows.fps,
      ),
    );
  }

  /** Shows `session`'s figures and `drawRate()` (frames drawn in the last second). */
  attach(session: CaptureSession, drawRate: () => number): void {
    clearInterval(this.#timer);
    this.#timer = setInterval(() => {
      const p = session.perf.snapshot();
      setText(this.#rows.latency, t('debug-latency-value', { median: fmt(p.latencyMedianMs), p95: fmt(p.latencyP95Ms) }));
      setText(this.#rows.core, t('debug-ms', { value: fmt(p.coreMsPerFrame, 2) }));
      setText(this.#rows.model, t('debug-ms', { value: fmt(p.modelMsPerFrame, 2) }));
      setText(this.#rows.frames, t('debug-frames-value', { frames: p.frames, dropped: p.droppedFrames }));
      setText(this.#rows.fps, String(drawRate()));
    }, 500);
  }
}
