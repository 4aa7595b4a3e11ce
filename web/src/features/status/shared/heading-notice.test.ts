import { describe, expect, it } from 'vitest';
import { t } from '../../../i18n';
import { headingNotice, REESTIMATED_NOTICE_MS } from './heading-notice';
import type { HeadingStats, NodeStats } from './stats';

const node = (heading?: HeadingStats) => ({ name: 'left_wrist', heading }) as NodeStats;
const text = (n: NodeStats) => {
  const notice = headingNotice(n);
  return notice && t(notice.key, { ...notice.values, node: 'Left wrist', reference: notice.values.reference ?? '' });
};

describe('headingNotice', () => {
  it('says nothing while the heading is trusted, or for an older core', () => {
    expect(headingNotice(node({ state: 'trusted', cause: null }))).toBeNull();
    expect(headingNotice(node())).toBeNull();
  });

  it('names the gap or the reboot that lost it and what to do', () => {
    expect(text(node({ state: 'lost', cause: 'gap', gap_s: 1.23, age_ms: 300 }))).toBe(
      'Left wrist: heading lost after a 1.2 s gap. Recalibrate or hold a T-pose (press T-pose); keep moving and it is re-estimated from the body.',
    );
    expect(text(node({ state: 'lost', cause: 'reboot', gap_s: null }))).toMatch(/^Left wrist: heading lost after a reboot\./);
  });

  it('reports a re-estimation with its correction for a while, then nothing', () => {
    const h: HeadingStats = { state: 'reestimated', cause: 'reboot', age_ms: 2000, correction_deg: -52.4, against: 'pelvis' };
    const notice = headingNotice(node(h))!;
    expect(notice.state).toBe('reestimated');
    expect(notice.values).toMatchObject({ reference: 'pelvis', degrees: '52' });
    expect(t(notice.key, { ...notice.values, node: 'Left wrist', reference: 'pelvis' })).toMatch(/re-estimated against the pelvis after a reboot \(turned 52°\)/);
    expect(headingNotice(node({ ...h, age_ms: REESTIMATED_NOTICE_MS + 1 }))).toBeNull();
  });

  it('says when the pelvis had no reference left and was kept as it was', () => {
    expect(text(node({ state: 'reestimated', cause: 'gap', gap_s: 5, age_ms: 10, correction_deg: 0, against: null }))).toMatch(
      /heading kept as it was after a 5\.0 s gap that every reference shared/,
    );
  });
});
