// Stream out: the pose, live, to VSeeFace / Warudo / VNyan / Blender (VMC protocol) and
// VRChat (OSC trackers) through `uip relay` on this computer. The panel holds the relay
// address and the protocol choice, and shows the link, the frames per second the relay
// sends, what was dropped and whether each target has a receiver. Frames come from the
// app (live capture, replay, re-processed recordings) through `onFrames`.
import { h, setText } from '../../../commons/dom';
import { t } from '../../../i18n';
import { RELAY_FRAME_FLOATS, relayMessage } from '../shared/relay-frames';
import { DEFAULT_RELAY_URL, type RelayOutput, type StreamChoice } from '../shared/relay-protocol';
import type { FrameLayout } from '../../live-capture/shared/pipeline-config';
import { RelayClient, type RelaySnapshot } from './relay-client';

const URL_KEY = 'uip-stream-relay-url';
const CHOICE_KEY = 'uip-stream-choice';

export class StreamOutPanel {
  readonly el: HTMLElement;
  readonly client: RelayClient;
  readonly #url: HTMLInputElement;
  readonly #vmc: HTMLInputElement;
  readonly #vrchat: HTMLInputElement;
  readonly #head: HTMLInputElement;
  readonly #toggle: HTMLButtonElement;
  readonly #state: HTMLParagraphElement;
  readonly #figures: HTMLParagraphElement;
  readonly #outputs: HTMLUListElement;
  readonly #relayError: HTMLParagraphElement;

  /** `heightM()` is the user's body height (the calibration panel's), m. */
  constructor(heightM: () => number) {
    const saved = (() => {
      try {
        return JSON.parse(localStorage.getItem(CHOICE_KEY) ?? '{}') as Partial<StreamChoice>;
      } catch {
        return {};
      }
    })();
    const box = (id: string, checked: boolean) => h('input', { type: 'checkbox', id, checked, onchange: () => this.#choiceChanged() });
    this.#url = h('input', { type: 'url', id: 'stream-url', value: localStorage.getItem(URL_KEY) ?? DEFAULT_RELAY_URL, spellcheck: false, size: 24 });
    this.#vmc = box('stream-vmc', saved.vmc ?? true);
    this.#vrchat = box('stream-vrchat', saved.vrchat ?? false);
    this.#head = box('stream-vrchat-head', saved.vrchat_head ?? false);
    this.#toggle = h('button', { type: 'button', id: 'stream-toggle', onclick: () => this.#toggleStreaming() }, t('stream-start'));
    this.#state = h('p', { class: 'stream-state', role: 'status', 'data-testid': 'stream-state', 'data-state': 'off' }, t('stream-off'));
    this.#figures = h('p', { class: 'stream-figures', 'data-testid': 'stream-figures' });
    this.#outputs = h('ul', { class: 'stream-outputs', 'data-testid': 'stream-outputs' });
    this.#relayError = h('p', { class: 'error', 'data-testid': 'stream-relay-error', hidden: true });
    this.client = new RelayClient(() => ({ vmc: this.#vmc.checked, vrchat: this.#vrchat.checked, vrchat_head: this.#head.checked, height_m: heightM() }));
    this.client.changes.on((s) => this.#show(s));
    const label = (input: HTMLInputElement, key: Parameters<typeof t>[0]) => h('label', { class: 'check' }, input, ' ', t(key));
    this.el = h(
      'section',
      { class: 'panel stream-out', 'aria-labelledby': 'stream-heading', 'data-testid': 'stream-out' },
      h('h2', { id: 'stream-heading' }, t('stream-heading')),
      h('p', { class: 'hint' }, t('stream-hint')),
      h('label', { class: 'stream-url' }, t('stream-relay'), ' ', this.#url),
      h('div', { class: 'stream-protocols' }, label(this.#vmc, 'stream-vmc'), label(this.#vrchat, 'stream-vrchat'), label(this.#head, 'stream-vrchat-head')),
      h('div', { class: 'button-row' }, this.#toggle),
      this.#state,
      this.#figures,
      this.#outputs,
      this.#relayError,
    );
  }

  /** Sends the frames of a batch that carry a pose (the app calls this for every source). */
  onFrames(frames: Float32Array, count: number, layout: FrameLayout, pelvisRestM: readonly number[] = [0, 0, 0]): void {
    if (this.client.snapshot.state === 'off') return;
    const message = relayMessage(frames, count, layout, pelvisRestM);
    if (message) this.client.send(message, message.length / RELAY_FRAME_FLOATS);
  }

  #toggleStreaming(): void {
    if (this.client.snapshot.state !== 'off') return this.client.stop();
    const url = this.#url.value.trim();
    localStorage.setItem(URL_KEY, url);
    this.client.start(url);
  }

  #choiceChanged(): void {
    localStorage.setItem(CHOICE_KEY, JSON.stringify({ vmc: this.#vmc.checked, vrchat: this.#vrchat.checked, vrchat_head: this.#head.checked }));
    this.client.sendChoice();
  }

  #show(s: RelaySnapshot): void {
    this.#state.dataset.state = s.state;
    this.#state.dataset.problem = s.problem ?? '';
    setText(this.#toggle, t(s.state === 'off' ? 'stream-start' : 'stream-stop'));
    this.#url.disabled = s.state !== 'off';
    const problem = s.problem ? t(`stream-problem-${s.problem}`, { url: s.url }) : '';
    const stateText =
      s.state === 'off'
        ? problem || t('stream-off')
        : s.state === 'connected'
          ? t('stream-connected', { url: s.url, version: s.hello?.version ?? '?' })
          : s.state === 'connecting'
            ? t('stream-connecting', { url: s.url })
            : t('stream-reconnecting', { problem, seconds: s.retryInS ?? 0 });
    setText(this.#state, stateText);
    const st = s.status;
    this.#figures.dataset.rate = st ? st.rate_hz.toFixed(1) : '';
    this.#figures.dataset.dropped = String(s.dropped + (st?.dropped ?? 0));
    setText(
      this.#figures,
      s.state === 'off' ? '' : t('stream-figures', { rate: st ? st.rate_hz.toFixed(1) : '0', sent: s.sent, dropped: s.dropped + (st?.dropped ?? 0), rejected: st?.rejected ?? 0 }),
    );
    this.#outputs.replaceChildren(...(st?.outputs ?? []).filter((o) => o.enabled).map((o) => this.#output(o)));
    this.#relayError.hidden = !s.relayError || s.state === 'off';
    setText(this.#relayError, s.relayError ?? '');
  }

  #output(o: RelayOutput): HTMLLIElement {
    const name = t(o.protocol === 'vmc' ? 'stream-vmc-short' : 'stream-vrchat-short');
    const state = o.receiver === 'refused' ? t('stream-receiver-refused') : t('stream-receiver-sending', { sent: o.sent });
    return h('li', { 'data-protocol': o.protocol, 'data-receiver': o.receiver }, t('stream-output', { name, target: o.target, state }), o.error ? ` (${o.error})` : '');
  }
}
