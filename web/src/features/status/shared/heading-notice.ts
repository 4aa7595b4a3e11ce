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
  const cause = h.cause === 'reboot' ? 'reboot' : 'gap';
  // A gap's length is always reported; '?' only if a core ever sends none.
  const seconds = h.gap_s != null && Number.isFinite(h.gap_s) ? h.gap_s.toFixed(1) : '?';
  const values: Record<string, string> = cause === 'gap' ? { seconds } : {};
  if (h.state === 'lost') return { node: n.name, state: 'lost', key: `heading-lost-${cause}`, values };
  if (h.age_ms != null && h.age_ms > REESTIMATED_NOTICE_MS) return null;
  values.degrees = Math.abs(h.correction_deg ?? 0).toFixed(0);
  if (h.against == null) return { node: n.name, state: 'reestimated', key: `heading-reanchored-${cause}`, values };
  return { node: n.name, state: 'reestimated', key: `heading-reestimated-${cause}`, values: { ...values, reference: h.against } };
}
