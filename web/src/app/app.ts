// The app shell: builds the panels and wires the source buttons to one CaptureSession.
// Everything here is glue; behaviour lives in the features (see features/README.md).
import { PipelineBridge } from '../client/worker-bridge';
import { h, setText } from '../commons/dom';
import { t } from '../i18n';
import { CalibrationPanel } from '../features/calibration/client/calibration-panel';
import { detectBleSupport } from '../features/live-capture/client/ble-support';
import { CaptureSession } from '../features/live-capture/client/capture-session';
import { DemoTransport, loadDemoIndex, maybeGunzip } from '../features/live-capture/client/demo-transport';
import { ReplayTransport } from '../features/live-capture/client/replay-transport';
import { SourcePanel } from '../features/live-capture/client/source-panel';
import { WebBluetoothTransport } from '../features/live-capture/client/web-bluetooth-transport';
import type { Transport } from '../features/live-capture/shared/transport';
import { DebugPanel } from '../features/status/client/debug-panel';
import { StatusPanel } from '../features/status/client/status-panel';
import type { LiveAvatar } from '../features/viewer/client/live-avatar';
import { ViewerPanel } from '../features/viewer/client/viewer-panel';

declare global {
  interface Window {
    __uip?: { session: CaptureSession; avatar: LiveAvatar };
  }
}

export function startApp(root: HTMLElement): void {
  const baseUrl = new URL(import.meta.env.BASE_URL, location.href);
  const session = new CaptureSession(new PipelineBridge(), { open: { poseModelUrl: new URL('models/uip', baseUrl).href } });
  const status = new StatusPanel();
  const storedHeight = Number(localStorage.getItem('uip-body-height-m'));
  if (storedHeight > 1 && storedHeight < 2.5) session.setBodyHeight(storedHeight);
  const calibration = new CalibrationPanel({ heightM: session.config.body_height_m });
  calibration.onHeight = (m) => {
    session.setBodyHeight(m);
    localStorage.setItem('uip-body-height-m', String(m));
  };
  const viewer = new ViewerPanel(new URL('avatar/body.glb', baseUrl).href);
  const debug = new DebugPanel();
  const coreLine = h('p', { class: 'core-state', 'data-testid': 'core-state' }, '');

  /** Starts `make()`'s transport in place of whatever runs. */
  const run = async (make: () => Transport | Promise<Transport>) => {
    source.showError(undefined);
    try {
      const transport = await make();
      setText(coreLine, t('app-core-loading'));
      const opened = await session.start(transport);
      setText(coreLine, t('app-core-ready', { version: opened.protocolVersion, core: t(`app-core-kind-${opened.coreKind}`) }));
      coreLine.dataset.core = opened.coreKind;
      source.setActive(transport.kind);
      calibration.setSession(session);
      viewer.setSession(opened);
    } catch (e) {
      source.setActive(undefined);
      calibration.setSession(undefined);
      viewer.setSession(undefined);
      if (!session.opened) setText(coreLine, '');
      source.showError(e instanceof Error ? e.message : String(e));
    }
  };

  const source = new SourcePanel({
    gateway: () => void run(() => new WebBluetoothTransport({ mode: 'gateway' })),
    direct: () => void run(() => new WebBluetoothTransport({ mode: 'direct' })),
    addNode: () => {
      const transport = session.transport;
      if (!(transport instanceof WebBluetoothTransport) || transport.mode !== 'direct') return;
      source.showError(undefined);
      transport.addNode().catch((e: unknown) => source.showError(e instanceof Error ? e.message : String(e)));
    },
    demo: () =>
      void run(async () => {
        const [first] = await loadDemoIndex(baseUrl.href);
        if (!first) throw new Error(t('source-demo-missing'));
        return new DemoTransport(new URL(`demo/${first.file}`, baseUrl), first);
      }),
    replay: (file) => void run(async () => new ReplayTransport(await maybeGunzip(new Uint8Array(await file.arrayBuffer())))),
    stop: () =>
      void session.stop().then(() => {
        source.setActive(undefined);
        calibration.setSession(undefined);
        viewer.setSession(undefined);
      }),
  });

  session.failures.on((e) => {
    source.setActive(undefined);
    calibration.setSession(undefined);
    viewer.setSession(undefined);
    source.showError(e.message);
  });
  session.autoCalibrations.on((r) => calibration.showAuto(r));
  status.attach(session);
  viewer.attach(session);
  debug.attach(session, () => viewer.avatar.fps);
  // For tests and the browser bench: the session and the avatar (no UI depends on it).
  window.__uip = { session, avatar: viewer.avatar };
  calibration.setSession(undefined);

  root.replaceChildren(
    h('header', { class: 'app-header' }, h('h1', {}, t('app-title')), h('p', { class: 'tagline' }, t('app-tagline'))),
    h(
      'main',
      { class: 'app-main' },
      h('div', { class: 'col col-controls' }, source.el, status.links.el, calibration.el, debug.el),
      h('div', { class: 'col col-status' }, viewer.el, status.el, status.plot.el),
    ),
    h('footer', { class: 'app-footer' }, coreLine),
  );
  status.plot.mount();
  void detectBleSupport().then((s) => source.setBleSupport(s));
}
