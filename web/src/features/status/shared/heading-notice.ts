// What the status panel says about a node whose heading the core no longer trusts
// (stats `heading`, uip_fusion::pipeline::Heading): lost after a gap or a reboot, or
// re-estimated from the body without a T-pose. Pure: the panel renders the message.
import type { MessageKey } from '../../../i18n';
import type { NodeStats } from './stats';

/** How long a re-estimation stays on the panel after it happened, ms. */
export const REESTIMATED_NOTICE_MS = 15_000;

export interface HeadingNotice {
  node: string;
  state: 'lost' | 'reestimated';
  key: MessageKey;
  /** Placeholder values; `node` and `reference` are node names, for the caller to translate. */
  values: Record<string, string>;
}

/** The notice for `n`, or null while its heading is trusted (or re-estimated long ago). */
export function headingNotice(n: NodeStats): HeadingNotice | null {
  const h = n.heading;
  if (!h || h.state === 'trusted') return null;
  const gap = h.cause === 'gap' && h.gap_s != null ? h.gap_s.toFixed(1) : null;
  const cause = gap == null ? 'reboot' : 'gap';
  if (h.state === 'lost') {
    return { node: n.name, state: 'lost', key: `heading-lost-${cause}`, values: gap == null ? {} : { seconds: gap } };
  }
  if (h.age_ms != null && h.age_ms > REESTIMATED_NOTICE_MS) return null;
  const values: Record<string, string> = { degrees: Math.abs(h.correction_deg ?? 0).toFixed(0) };
  if (gap != null) values.seconds = gap;
  if (h.against == null) return { node: n.name, state: 'reestimated', key: `heading-reanchored-${cause}`, values };
  return { node: n.name, state: 'reestimated', key: `heading-reestimated-${cause}`, values: { ...values, reference: h.against } };
}
