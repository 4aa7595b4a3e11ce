// The avatar panel of the main screen: the live avatar, which model runs (or why none
// does), and a follow-camera switch. The body is public/avatar/body.glb (CC0).
import { h, setText } from '../../../commons/dom';
import { t } from '../../../i18n';
import type { PipelineBridge } from '../../../client/worker-bridge';
import type { OpenResult } from '../../live-capture/shared/pipeline-config';
import { LiveAvatar } from './live-avatar';

export class ViewerPanel {
  readonly el: HTMLElement;
  readonly avatar: LiveAvatar;
  readonly #model = h('p', { class: 'viewer-model', 'data-testid': 'pose-model' }, t('viewer-model-none'));
  readonly #stage = h('div', { class: 'avatar-stage', 'data-testid': 'avatar-stage' });

  constructor(glbUrl: string) {
    const follow = h('input', { type: 'checkbox', id: 'viewer-follow', checked: true });
    follow.addEventListener('change', () => (this.avatar.followBody = follow.checked));
    this.el = h(
      'section',
      { class: 'panel viewer', 'aria-labelledby': 'viewer-heading' },
      h('h2', { id: 'viewer-heading' }, t('viewer-heading')),
      this.#stage,
      h('div', { class: 'viewer-controls' }, h('label', { for: 'viewer-follow' }, follow, ' ', t('viewer-follow')), this.#model),
    );
    this.avatar = new LiveAvatar(this.#stage);
    this.avatar.load(glbUrl).catch((e: unknown) => setText(this.#model, t('viewer-avatar-failed', { error: String(e) })));
  }

  /** Live poses come straight from `bridge`'s worker (a MessagePort, set up again
   * whenever the bridge starts a worker). */
  attach(bridge: Pick<PipelineBridge, 'connectAvatar'>): void {
    bridge.connectAvatar((port) => this.avatar.attachPipeline(port));
  }

  /** A session opened (model info) or stopped (undefined). */
  setSession(opened: OpenResult | undefined): void {
    if (!opened) {
      this.avatar.stop();
      setText(this.#model, t('viewer-model-none'));
      return;
    }
    this.avatar.stop(); // a new session: rest pose until its first pose
    this.avatar.start();
    if (opened.poseModel) {
      const m = opened.poseModel;
      setText(this.#model, t('viewer-model', { name: m.name, params: (m.params / 1e6).toFixed(2), licence: m.licence }));
    } else setText(this.#model, t('viewer-model-missing', { error: opened.poseModelError ?? t('viewer-model-none') }));
  }
}
