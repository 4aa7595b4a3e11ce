// Where packets come from: Web Bluetooth (gateway, or one link per node), a recording,
// or the demo. When Web Bluetooth is missing the panel says why and what to do, and
// offers the demo. Buttons only: the app decides what each does.
import { h, setText } from '../../../commons/dom';
import { t, type MessageKey } from '../../../i18n';
import type { TransportKind } from '../shared/transport';
import { bleMissingMessage, type BleSupport } from './ble-support';

export interface SourceActions {
  gateway(): void;
  direct(): void;
  addNode(): void;
  demo(): void;
  replay(file: File): void;
  stop(): void;
}

export class SourcePanel {
  readonly el: HTMLElement;
  readonly #notice: HTMLDivElement;
  readonly #state: HTMLParagraphElement;
  readonly #error: HTMLParagraphElement;
  readonly #gateway: HTMLButtonElement;
  readonly #direct: HTMLButtonElement;
  readonly #addNode: HTMLButtonElement;
  readonly #stop: HTMLButtonElement;
  readonly #file: HTMLInputElement;
  #ble: BleSupport | undefined;

  constructor(actions: SourceActions) {
    const button = (id: string, key: MessageKey, onclick: () => void, hint?: MessageKey) =>
      h('button', { type: 'button', id, onclick, 'aria-describedby': hint ? `${id}-hint` : undefined }, t(key));
    const hint = (id: string, key: MessageKey) => h('p', { class: 'hint', id: `${id}-hint` }, t(key));

    this.#gateway = button('source-gateway', 'source-gateway', actions.gateway, 'source-gateway-hint');
    this.#direct = button('source-direct', 'source-direct', actions.direct, 'source-direct-hint');
    this.#addNode = button('source-add-node', 'source-add-node', actions.addNode);
    this.#addNode.hidden = true;
    this.#stop = button('source-stop', 'source-stop', actions.stop);
    this.#stop.disabled = true;
    this.#file = h('input', {
      type: 'file',
      accept: '.uipraw,.gz,.uiprec,application/octet-stream,application/zip',
      hidden: true,
      onchange: () => {
        const f = this.#file.files?.[0];
        if (f) actions.replay(f);
        this.#file.value = '';
      },
    });
    const demo = button('source-demo', 'source-demo', actions.demo, 'source-demo-hint');
    const replay = button('source-replay', 'source-replay', () => this.#file.click());
    this.#notice = h('div', { class: 'notice', role: 'status', 'data-testid': 'ble-missing', hidden: true });
    this.#state = h('p', { class: 'source-state', 'data-testid': 'source-state' }, t('source-none'));
    this.#error = h('p', { class: 'error', role: 'alert', 'data-testid': 'source-error', hidden: true });

    this.el = h(
      'section',
      { class: 'panel source', 'aria-labelledby': 'source-heading' },
      h('h2', { id: 'source-heading' }, t('source-heading')),
      this.#notice,
      h('div', { class: 'source-option' }, this.#gateway, hint('source-gateway', 'source-gateway-hint')),
      h('div', { class: 'source-option' }, this.#direct, this.#addNode, hint('source-direct', 'source-direct-hint')),
      h('div', { class: 'source-option' }, demo, replay, this.#file, hint('source-demo', 'source-demo-hint')),
      h('div', { class: 'button-row' }, this.#stop),
      this.#state,
      this.#error,
    );
    this.#actions = actions;
  }

  readonly #actions: SourceActions;

  /** Shows what Web Bluetooth can do here; disables its buttons where it is missing. */
  setBleSupport(s: BleSupport) {
    this.#ble = s;
    const missing = !s.available;
    this.#gateway.disabled = missing;
    this.#direct.disabled = missing;
    if (s.available && s.adapter) {
      this.#notice.hidden = true;
      return;
    }
    const title = s.available ? t('ble-no-adapter') : t('ble-missing-title');
    const body = s.available ? null : h('p', {}, t(bleMissingMessage(s)));
    this.#notice.dataset.reason = s.available ? 'no-adapter' : s.reason;
    this.#notice.replaceChildren(
      h('p', { class: 'notice-title' }, title),
      body ?? '',
      h('p', {}, t('ble-demo-offer'), ' ', h('button', { type: 'button', id: 'notice-demo', onclick: () => this.#actions.demo() }, t('source-demo'))),
    );
    this.#notice.hidden = false;
  }

  /** Reflects the running source (undefined: none). */
  setActive(kind: TransportKind | undefined) {
    setText(this.#state, kind ? t('source-active', { source: t(`source-kind-${kind}` as MessageKey) }) : t('source-none'));
    this.#state.dataset.kind = kind ?? '';
    this.#stop.disabled = !kind;
    this.#addNode.hidden = kind !== 'ble-direct';
    this.#addNode.disabled = !(this.#ble?.available ?? false);
  }

  showError(message: string | undefined) {
    this.#error.hidden = !message;
    setText(this.#error, message ? t('source-error', { error: message }) : '');
  }
}
