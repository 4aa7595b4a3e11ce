// The status panel's heading notices: one line per node whose heading the core no
// longer trusts (shared/heading-notice.ts), hidden while every heading is trusted.
import { h, setText } from '../../../commons/dom';
import { t, type MessageKey } from '../../../i18n';
import { headingNotice } from '../shared/heading-notice';
import type { NodeStats } from '../shared/stats';

const nodeName = (name: string) => t(`node-${name}` as MessageKey);

export class HeadingNotices {
  readonly el: HTMLUListElement;

  constructor() {
    this.el = h('ul', { class: 'heading-notices', 'data-testid': 'heading-notices', role: 'status', 'aria-live': 'polite', hidden: true });
  }

  update(nodes: readonly NodeStats[]) {
    const notices = nodes.map(headingNotice).filter((n) => n != null);
    this.el.hidden = notices.length === 0;
    // Rebuilt at the stats rate (a few per second); the list is at most six lines.
    this.el.replaceChildren(
      ...notices.map((n) => {
        const values: Record<string, string> = { ...n.values, node: nodeName(n.node) };
        if (n.values.reference) values.reference = nodeName(n.values.reference).toLowerCase();
        const li = h('li', { 'data-node': n.node, 'data-state': n.state });
        setText(li, t(n.key, values));
        return li;
      }),
    );
  }

  clear() {
    this.el.replaceChildren();
    this.el.hidden = true;
  }
}
