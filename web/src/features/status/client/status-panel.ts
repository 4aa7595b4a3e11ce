// The status feature's UI: links, per-node table, per-pair table, decode errors and the
// live plot, fed by a CaptureSession. A thin layer: every number comes from the core.
import { h, setText } from '../../../commons/dom';
import { t } from '../../../i18n';
import type { CaptureSession, LinkStatus } from '../../live-capture/client/capture-session';
import type { PipelineStats } from '../shared/stats';
import { HeadingNotices } from './heading-notices';
import { LinkList } from './link-list';
import { NodeTable } from './node-table';
import { PairTable } from './pair-table';
import { SignalPlot } from './signal-plot';

export class StatusPanel {
  readonly el: HTMLElement;
  readonly links = new LinkList();
  readonly nodes = new NodeTable();
  readonly pairs = new PairTable();
  readonly plot = new SignalPlot();
  readonly headings = new HeadingNotices();
  readonly #errors: HTMLParagraphElement;
  #nodeLinks = new Map<string, LinkStatus>();
  #detach: (() => void)[] = [];

  constructor() {
    this.#errors = h('p', { class: 'decode-errors', 'data-testid': 'decode-errors', hidden: true });
    this.el = h(
      'section',
      { class: 'panel status', 'aria-labelledby': 'status-heading' },
      h('h2', { id: 'status-heading' }, t('status-heading')),
      h('div', { class: 'table-wrap' }, this.nodes.el),
      this.headings.el,
      this.#errors,
      h('div', { class: 'table-wrap' }, this.pairs.el),
    );
  }

  /** Follows `session` until the returned function is called. */
  attach(session: CaptureSession): () => void {
    this.detach();
    this.links.clear();
    this.nodes.reset();
    this.pairs.reset();
    this.plot.clear();
    this.headings.clear();
    this.#nodeLinks.clear();
    this.#detach = [
      session.stats.on((s) => this.#onStats(s, session.nowMs())),
      session.links.on((ls) => this.#onLinks(ls)),
      session.frames.on((f) => this.plot.push(f)),
    ];
    return () => this.detach();
  }

  detach() {
    this.#detach.forEach((d) => d());
    this.#detach = [];
  }

  #onStats(s: PipelineStats, nowMs: number) {
    this.nodes.update(s.nodes, this.#nodeLinks, nowMs);
    this.headings.update(s.nodes);
    this.pairs.update(s.pairs, nowMs);
    const errors = Object.entries(s.decode_errors);
    this.#errors.hidden = errors.length === 0;
    setText(this.#errors, errors.length ? t('status-decode-errors', { list: errors.map(([c, n]) => `${c} × ${n}`).join(', ') }) : '');
  }

  #onLinks(ls: readonly LinkStatus[]) {
    this.links.update(ls);
    this.#nodeLinks = new Map(ls.filter((l) => l.node).map((l) => [l.node!, l]));
    this.nodes.updateLinks(this.#nodeLinks);
  }
}
