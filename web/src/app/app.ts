// The app shell: builds the panels and wires the source buttons to one CaptureSession.
// Everything here is glue; behaviour lives in the features (see features/README.md).
import { PipelineBridge } from '../client/worker-bridge';
import { h, setText } from '../commons/dom';
import { t } from '../i18n';
import { CalibrationPanel } from '../features/calibration/client/calibration-panel';
import { detectBleSupport } from '../features/live-capture/client/ble-support';
import { CaptureSession } from '../features/live-capture/client/capture-session';
import { DemoTransport, loadDemoIndex } from '../features/live-capture/client/demo-transport';
import { ReplayTransport } from '../features/live-capture/client/replay-transport';
import { SourcePanel } from '../features/live-capture/client/source-panel';
import { WebBluetoothTransport } from '../features/live-capture/client/web-bluetooth-transport';
import { layoutRange } from '../features/live-capture/shared/pipeline-config';
import { unpackRecords } from '../features/live-capture/shared/raw-stream';
import type { Transport } from '../features/live-capture/shared/transport';
import { gunzipBounded } from '../features/recordings/client/bounded-read';
import { RECORDING_LIMITS, RecordingLimitError } from '../features/recordings/shared/recording-file';
import { Library, type LoadedRecording } from '../features/recordings/client/library';
import { reprocess } from '../features/recordings/client/reprocess';
import { Recorder } from '../features/recordings/client/recorder';
import { RecordingStore } from '../features/recordings/client/recording-store';
import { RecordingsPanel } from '../features/recordings/client/recordings-panel';
import { DebugPanel } from '../features/status/client/debug-panel';
import { StatusPanel } from '../features/status/client/status-panel';
import type { LiveAvatar } from '../features/viewer/client/live-avatar';
import { ViewerPanel } from '../features/viewer/client/viewer-panel';
import { StreamOutPanel } from '../features/stream-out/client/stream-out-panel';

declare global {
  interface Window {
    /** The scripting handle (browser console, tests, benches); no UI depends on it. */
    uip?: {
      session: CaptureSession;
      avatar: LiveAvatar;
      library: Library;
      recorder: Recorder;
      streamOut: StreamOutPanel;
      refresh(): unknown;
      reprocess(rec: LoadedRecording): Promise<unknown>;
    };
  }
}

/** What the shell tells its entry point. */
export interface StartedApp {
  /** Resolves once the first pose is on its way to the avatar, or at once when no demo
   * starts (a `?session=` link, `?demo=0`). */
  firstPose: Promise<void>;
  /** The demo started (the default source). */
  demo: boolean;
}

export function startApp(root: HTMLElement): StartedApp {
  const baseUrl = new URL(import.meta.env.BASE_URL, location.href);
  const bridge = new PipelineBridge();
  const poseModelUrl = new URL('models/uip', baseUrl).href;
  const session = new CaptureSession(bridge, { open: { poseModelUrl } });
  /** The raw-stream reader: the wasm core's, in the worker. */
  const parseRawStream = async (file: Uint8Array, signal = new AbortController().signal) =>
    unpackRecords(await bridge.parseRawStream(signal, file));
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
  // Files are read and written in a worker of their own, one per file.
  const library = new Library(new RecordingStore(), () => new PipelineBridge());
  const recorder = new Recorder(library.store);
  // Stream out takes the pose of every source: live capture and the demo (session
  // frames) and replayed or re-processed recordings (showFrames below).
  const streamOut = new StreamOutPanel(() => session.config.body_height_m);
  session.frames.on((e) => streamOut.onFrames(e.frames, e.count, e.layout, e.pelvisRestM));
  let reprocessBridge: PipelineBridge | undefined;
  const recordings = new RecordingsPanel({
    session,
    recorder,
    library,
    // Its own worker: re-processing must not reset the live session's core.
    reprocessBridge: () => (reprocessBridge ??= new PipelineBridge()),
    reprocessOpen: { poseModelUrl },
    avatarUrl: new URL('avatar/body.glb', baseUrl).href,
    // Replay drives the plots and, when the frames carry poses, the avatar.
    showFrames: (e) => {
      status.plot.push(e);
      streamOut.onFrames(e.frames, e.count, e.layout, e.pelvisRestM);
      viewer.avatar.start();
      viewer.avatar.showFrames(e);
    },
  });
  window.uip = {
    library,
    recorder,
    session,
    streamOut,
    avatar: viewer.avatar,
    refresh: () => recordings.refresh(),
    /** Re-processes a loaded recording in a fresh worker of its own (then stopped). */
    reprocess: async (rec: LoadedRecording) => {
      const fresh = new PipelineBridge();
      try {
        return await reprocess(rec, fresh, { open: { poseModelUrl } });
      } finally {
        fresh.terminate();
      }
    },
  };
  const coreLine = h('p', { class: 'core-state', 'data-testid': 'core-state' }, '');
  // Which mode the host gave us (docs/deploy.md): with COOP/COEP the page is cross-origin
  // isolated (SharedArrayBuffer, memory measurement); without, everything still runs, as
  // the app uses one thread for the model either way.
  const isolated = globalThis.crossOriginIsolated === true;
  const modeLine = h('p', { class: 'app-mode', 'data-testid': 'app-mode', 'data-mode': isolated ? 'isolated' : 'plain' }, t(isolated ? 'app-mode-isolated' : 'app-mode-plain'));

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
      recordings.setSourceRunning(true);
    } catch (e) {
      source.setActive(undefined);
      calibration.setSession(undefined);
      viewer.setSession(undefined);
      recordings.setSourceRunning(false);
      if (!session.opened) setText(coreLine, '');
      source.showError(e instanceof Error ? e.message : String(e));
    }
  };

  const startDemo = () =>
    void run(async () => {
      const [first] = await loadDemoIndex(baseUrl.href);
      if (!first) throw new Error(t('source-demo-missing'));
      return new DemoTransport(new URL(`demo/${first.file}`, baseUrl), parseRawStream, first);
    });
  const source = new SourcePanel({
    gateway: () => void run(() => new WebBluetoothTransport({ mode: 'gateway' })),
    direct: () => void run(() => new WebBluetoothTransport({ mode: 'direct' })),
    addNode: () => {
      const transport = session.transport;
      if (!(transport instanceof WebBluetoothTransport) || transport.mode !== 'direct') return;
      source.showError(undefined);
      transport.addNode().catch((e: unknown) => source.showError(e instanceof Error ? e.message : String(e)));
    },
    demo: () => startDemo(),
    replay: (file) =>
      void run(async () => {
        // Refused before a byte is read when the file is over the limit.
        if (file.size > RECORDING_LIMITS.fileBytes) {
          throw new RecordingLimitError('fileBytes', `${file.name} is ${Math.round(file.size / 2 ** 20)} MiB, over the limit of ${RECORDING_LIMITS.fileBytes / 2 ** 20} MiB`, 'file');
        }
        const bytes = await gunzipBounded(new Uint8Array(await file.arrayBuffer()));
        // A .uiprec (a zip) replays its raw packets; anything else is read as a raw stream.
        if (bytes[0] === 0x50 && bytes[1] === 0x4b) return new ReplayTransport(unpackRecords((await library.open(bytes)).raw));
        return new ReplayTransport(unpackRecords(await library.bridge.parseRawStream(new AbortController().signal, bytes)));
      }),
    stop: () =>
      void session.stop().then(() => {
        source.setActive(undefined);
        calibration.setSession(undefined);
        viewer.setSession(undefined);
        recordings.setSourceRunning(false);
      }),
  });

  session.failures.on((e) => {
    recordings.setSourceRunning(false);
    source.setActive(undefined);
    calibration.setSession(undefined);
    viewer.setSession(undefined);
    source.showError(e.message);
  });
  session.autoCalibrations.on((r) => calibration.showAuto(r));
  status.attach(session);
  viewer.attach(bridge);
  debug.attach(session, () => viewer.avatar.fps);
  calibration.setSession(undefined);

  root.replaceChildren(
    h('header', { class: 'app-header' }, h('h1', {}, t('app-title')), h('p', { class: 'tagline' }, t('app-tagline'))),
    h(
      'main',
      { class: 'app-main' },
      h('div', { class: 'col col-controls' }, source.el, calibration.el, recordings.el, streamOut.el, status.links.el, debug.el),
      h('div', { class: 'col col-status' }, viewer.el, status.el, status.plot.el),
    ),
    h('footer', { class: 'app-footer' }, coreLine, modeLine, ' ', h('a', { href: new URL('licenses.md', baseUrl).href }, t('app-licences'))),
  );
  status.plot.mount();
  void detectBleSupport().then((s) => source.setBleSupport(s));
  recordings.setSourceRunning(false);
  // ?session=<url of a .uiprec>: open it read-only (same origin, or a CORS-enabled URL).
  const params = new URLSearchParams(location.search);
  const sessionParam = params.get('session');
  void recordings.init(sessionParam ? new URL(sessionParam, location.href).href : undefined);
  // The demo is the default source: the avatar moves on opening, with no hardware.
  // Connecting nodes (or opening a recording) replaces it; `?demo=0` starts with none.
  const demo = !sessionParam && params.get('demo') !== '0';
  const firstPose = new Promise<void>((resolve) => {
    if (!demo) return resolve();
    const off = session.frames.on((e) => {
      const rot = layoutRange(e.layout, 'pose_local_wxyz');
      if (rot && e.count > 0 && Number.isFinite(e.frames[(e.count - 1) * e.layout.stride + rot[0]]!)) {
        off();
        resolve();
      }
    });
  });
  if (demo) startDemo();
  return { firstPose, demo };
}
