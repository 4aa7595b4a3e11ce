// Guided calibration: "Calibrate" walks through still -> T-pose -> heading, and each step
// also has its own button. A step counts down (get into the pose), holds for its window,
// then asks the core to calibrate over that window of the session clock. The answer
// (applied, or refused with the core's reason, e.g. "moved during the window") is
// announced; a refused step stops the walk so the wearer can redo it. Body height goes
// to the core when the next session opens.
import { h, setText } from '../../../commons/dom';
import { t, type MessageKey } from '../../../i18n';
import type { CaptureSession } from '../../live-capture/client/capture-session';
import type { CalibrationResult } from '../shared/steps';
import { CALIBRATION_STEPS, STEP_HOLD_MS, STEP_LEAD_MS, type CalibrationStep } from '../shared/steps';

export class CalibrationPanel {
  readonly el: HTMLElement;
  readonly #buttons: HTMLButtonElement[];
  readonly #status: HTMLParagraphElement;
  readonly #auto = h('p', { class: 'calibration-auto', 'data-testid': 'calibration-auto' });
  readonly #height: HTMLInputElement;
  #session: CaptureSession | undefined;
  #timer: ReturnType<typeof setInterval> | undefined;
  /** Called with the body height (m) the wearer entered. */
  onHeight: ((heightM: number) => void) | undefined;

  constructor(opts: { leadMs?: number; holdMs?: Partial<Record<CalibrationStep, number>>; heightM?: number } = {}) {
    const lead = opts.leadMs ?? STEP_LEAD_MS;
    const hold = (step: CalibrationStep) => opts.holdMs?.[step] ?? STEP_HOLD_MS[step];
    this.#status = h('p', { class: 'calibration-status', 'aria-live': 'polite', 'data-testid': 'calibration-status' });
    const guided = h('button', { type: 'button', 'data-step': 'all', disabled: true, onclick: () => void this.#walk(lead, hold) }, t('calibration-guided'));
    this.#buttons = [
      guided,
      ...CALIBRATION_STEPS.map((step) =>
        h(
          'button',
          { type: 'button', 'data-step': step, disabled: true, onclick: () => void this.#run(step, lead, hold(step)).then(() => this.#enable()) },
          t(`calibration-step-${step}` as MessageKey),
        ),
      ),
    ];
    this.#height = h('input', { type: 'number', id: 'calibration-height', min: 120, max: 220, step: 1, value: Math.round(100 * (opts.heightM ?? 1.75)) });
    this.#height.addEventListener('change', () => {
      const cm = Number(this.#height.value);
      if (cm >= 120 && cm <= 220) this.onHeight?.(cm / 100);
      else this.#height.value = String(Math.min(220, Math.max(120, Math.round(cm) || 175)));
    });
    this.el = h(
      'section',
      { class: 'panel calibration', 'aria-labelledby': 'calibration-heading' },
      h('h2', { id: 'calibration-heading' }, t('calibration-heading')),
      h('p', { class: 'hint' }, t('calibration-hint')),
      h('div', { class: 'button-row' }, ...this.#buttons),
      this.#status,
      this.#auto,
      h('label', { for: 'calibration-height', class: 'height-row' }, t('calibration-height'), ' ', this.#height, ' cm'),
    );
  }

  /** What the stream's own calibration (the demo's T-pose) gave. */
  showAuto(r: CalibrationResult) {
    const step = t(`calibration-step-${r.step}` as MessageKey);
    setText(this.#auto, t('calibration-auto', { step, result: r.ok ? t('calibration-applied') : (r.reason ?? '') }));
  }

  /** Every step in order; stops at the first refused one. */
  async #walk(leadMs: number, hold: (s: CalibrationStep) => number) {
    for (const step of CALIBRATION_STEPS) {
      const ok = await this.#run(step, leadMs, hold(step));
      if (!ok) break;
    }
    this.#enable();
  }

  #enable() {
    if (this.#session) for (const b of this.#buttons) b.disabled = false;
  }

  /** The session steps run on; undefined disables the buttons. */
  setSession(session: CaptureSession | undefined) {
    this.#session = session;
    clearInterval(this.#timer);
    for (const b of this.#buttons) b.disabled = !session;
    setText(this.#status, session ? '' : t('calibration-needs-source'));
  }

  /** One step; true when the core applied it. */
  async #run(step: CalibrationStep, leadMs: number, holdMs: number): Promise<boolean> {
    const session = this.#session;
    if (!session) return false;
    const label = t(`calibration-step-${step}` as MessageKey);
    for (const b of this.#buttons) b.disabled = true;
    const startMs = session.nowMs() + leadMs;
    const endMs = startMs + holdMs;
    await new Promise<void>((resolve) => {
      const tick = () => {
        const now = session.nowMs();
        if (now >= endMs) {
          clearInterval(this.#timer);
          return resolve();
        }
        const [key, left] = now < startMs ? (['calibration-countdown', startMs - now] as const) : (['calibration-holding', endMs - now] as const);
        setText(this.#status, t(key, { step: label, seconds: Math.ceil(left / 1000) }));
      };
      tick();
      this.#timer = setInterval(tick, 100);
    });
    try {
      const r = await session.calibrate(step, startMs, endMs);
      setText(this.#status, r.ok ? t('calibration-ok', { step: label }) : t('calibration-refused', { step: label, reason: r.reason ?? '' }));
      if (this.#status.dataset) this.#status.dataset.result = r.ok ? 'ok' : 'refused';
      return r.ok;
    } catch (e) {
      setText(this.#status, t('calibration-refused', { step: label, reason: e instanceof Error ? e.message : String(e) }));
      this.#status.dataset.result = 'refused';
      return false;
    }
  }
}
