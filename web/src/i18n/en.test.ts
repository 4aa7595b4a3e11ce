// Keys built at run time (`node-${name}`, `link-state-${state}`, ...) escape the type
// check; this test holds the table to every value they can take.
import { describe, expect, it } from 'vitest';
import { CALIBRATION_STEPS } from '../features/calibration/shared/steps';
import { STATUS_FLAGS } from '../features/status/shared/stats';
import { NODE_NAMES } from '../shared/protocol';
import { en } from './en';
import { t } from './index';

const LINK_STATES = ['connecting', 'connected', 'reconnecting', 'disconnected', 'failed', 'restarted'];
const TRANSPORT_KINDS = ['ble-gateway', 'ble-direct', 'replay', 'demo'];

describe('i18n', () => {
  it('has every dynamically built key', () => {
    const keys = [
      ...NODE_NAMES.map((n) => `node-${n}`),
      ...LINK_STATES.map((s) => `link-state-${s}`),
      ...STATUS_FLAGS.map((f) => `flag-${f}`),
      ...CALIBRATION_STEPS.map((s) => `calibration-step-${s}`),
      ...TRANSPORT_KINDS.map((k) => `source-kind-${k}`),
      ...['pipeline'].map((k) => `app-core-kind-${k}`),
      ...['gateway', 'demo', 'replay'].map((l) => `link-${l}`),
    ];
    expect(keys.filter((k) => !(k in en))).toEqual([]);
  });

  it('fills in values and leaves unknown placeholders visible', () => {
    expect(t('status-ago', { seconds: '1.5' })).toBe('1.5 s ago');
    expect(t('link-reconnects', {})).toBe('{count} reconnections');
  });
});
