// Per-node status table: one row per node, keyed by node name (stable across updates:
// rows are built once and their cells updated in place). Private parts (Header, Row,
// Cell) stay in this file. Every cell carries `data-col` and, for numbers, `data-value`,
// so tests read what the user sees.
import { h, setText } from '../../../commons/dom';
import { t, type MessageKey } from '../../../i18n';
import { NODE_NAMES } from '../../../shared/protocol';
import type { LinkStatus } from '../../live-capture/client/capture-session';
import { LinkHealth } from '../shared/link-health';
import { isConnected, packetTotals, statusFlags, type NodeStats } from '../shared/stats';
import { fixed, percent } from './format';

/** Columns, in order: key and header label. */
const COLUMNS: { key: string; label: MessageKey }[] = [
  { key: 'name', label: 'status-node-name' }, // node, as a row header
  { key: 'link', label: 'status-node-link' }, // its link (direct) or whether it is heard (gateway)
  { key: 'battery', label: 'status-node-battery' }, // % and volts, from status packets
  { key: 'rate', label: 'status-node-rate' }, // IMU samples per second
  { key: 'packets', label: 'status-node-packets' }, // IMU + UWB packets received
  { key: 'loss', label: 'status-node-loss' }, // share lost so far, and count
  { key: 'signal', label: 'status-node-signal' }, // share delivered over the last 2 s
  { key: 'last-seen', label: 'status-node-last-seen' }, // time since the last packet
  { key: 'flags', label: 'status-node-flags' }, // status flags and temperature
];

function Header(): HTMLTableSectionElement {
  return h('thead', {}, h('tr', {}, ...COLUMNS.map((c) => h('th', { scope: 'col' }, t(c.label)))));
}

class Row {
  readonly el: HTMLTableRowElement;
  readonly #cells = new Map<string, HTMLElement>();
  readonly #meter: HTMLMeterElement;
  readonly #signalText: HTMLSpanElement;

  constructor(readonly node: string) {
    this.el = h('tr', { 'data-node': node });
    for (const c of COLUMNS) {
      const cell =
        c.key === 'name'
          ? h('th', { scope: 'row', 'data-col': c.key, 'data-label': t(c.label) }, t(`node-${node}` as MessageKey))
          : h('td', { 'data-col': c.key, 'data-label': t(c.label) }, t('status-no-data'));
      this.#cells.set(c.key, cell);
      this.el.append(cell);
    }
    this.#meter = h('meter', { min: 0, max: 1, low: 0.8, high: 0.95, optimum: 1, value: 0, 'aria-label': t('status-node-signal') });
    this.#signalText = h('span', {}, t('status-no-data'));
    this.#cells.get('signal')!.replaceChildren(this.#meter, ' ', this.#signalText);
  }

  #cell(key: string, text: string | null, value?: number | string | null) {
    const c = this.#cells.get(key)!;
    setText(c, text ?? t('status-no-data'));
    if (value !== undefined) c.dataset.value = value == null ? '' : String(value);
  }

  #stats: NodeStats | undefined;

  /** Link cell: the node's own link in direct mode, else whether the core hears it. */
  updateLink(link: LinkStatus | undefined) {
    const n = this.#stats;
    if (link) {
      const text =
        link.state === 'reconnecting'
          ? t('link-state-reconnecting', { attempt: link.attempt ?? 1, seconds: fixed((link.retryInMs ?? 0) / 1000, 1)! })
          : t(`link-state-${link.state}` as MessageKey);
      this.#cell('link', link.reconnects ? `${text} · ${t('link-reconnects', { count: link.reconnects })}` : text, link.state);
      this.#cells.get('link')!.dataset.reconnects = String(link.reconnects);
    } else {
      const heard = n ? isConnected(n) : false;
      this.#cell('link', n ? t(heard ? 'status-node-receiving' : 'status-node-silent') : null, heard ? 'receiving' : 'silent');
    }
  }

  update(n: NodeStats | undefined, link: LinkStatus | undefined, delivery: number | null) {
    this.#stats = n;
    this.el.dataset.connected = String(n ? isConnected(n) : false);
    this.updateLink(link);
    if (!n) return;
    this.el.dataset.heading = n.heading?.state ?? 'trusted';
    this.#cell(
      'battery',
      n.battery_percent != null || n.battery_mv != null
        ? t('status-battery-detail', {
            percent: n.battery_percent ?? t('status-no-data'),
            volts: fixed(n.battery_mv == null ? null : n.battery_mv / 1000, 2) ?? t('status-no-data'),
          })
        : null,
      n.battery_percent,
    );
    const rate = fixed(n.imu_rate_hz, 0);
    this.#cell('rate', rate == null ? null : t('status-hz', { value: rate }), fixed(n.imu_rate_hz, 1));
    // IMU and UWB packets together (status packets are not sequence-counted).
    const { received, lost } = packetTotals(n);
    this.#cell('packets', String(received), received);
    this.#cells.get('packets')!.title = t('status-packets-detail', { imu: n.packets, uwb: n.uwb_packets ?? 0 });
    const lossShare = received + lost > 0 ? lost / (received + lost) : 0;
    this.#cell('loss', t('status-loss-detail', { percent: fixed(lossShare * 100, 1)!, lost }), lost);
    this.#meter.value = delivery ?? 0;
    setText(this.#signalText, delivery == null ? t('status-no-data') : t('status-percent', { value: percent(delivery)! }));
    this.#cells.get('signal')!.dataset.value = delivery == null ? '' : String(delivery);
    this.#cell('last-seen', n.last_seen_ms == null ? t('status-never') : t('status-ago', { seconds: fixed(n.last_seen_ms / 1000, 1)! }), n.last_seen_ms);
    const flags = statusFlags(n.flags).map((f) => t(`flag-${f}` as MessageKey));
    if (n.temperature_c != null) flags.push(t('status-temperature', { value: fixed(n.temperature_c, 1)! }));
    this.#cell('flags', flags.length ? flags.join(', ') : null, n.flags);
  }
}

export class NodeTable {
  readonly el: HTMLTableElement;
  readonly #rows: Row[];
  readonly #health = new LinkHealth();

  constructor() {
    this.#rows = NODE_NAMES.map((n) => new Row(n));
    this.el = h(
      'table',
      { class: 'status-table node-table' },
      h('caption', {}, t('status-nodes-caption')),
      Header(),
      h('tbody', {}, ...this.#rows.map((r) => r.el)),
    );
  }

  /** `links`: direct-mode links by node; `nowMs`: when the snapshot was taken (session clock). */
  update(nodes: readonly NodeStats[], links: ReadonlyMap<string, LinkStatus>, nowMs: number) {
    this.#health.update(nodes, nowMs);
    const byName = new Map(nodes.map((n) => [n.name, n]));
    for (const r of this.#rows) r.update(byName.get(r.node), links.get(r.node), this.#health.delivery(r.node));
  }

  /** Link states only (between stats snapshots). */
  updateLinks(links: ReadonlyMap<string, LinkStatus>) {
    for (const r of this.#rows) if (links.has(r.node)) r.updateLink(links.get(r.node));
  }

  reset() {
    this.#health.clear();
  }
}
