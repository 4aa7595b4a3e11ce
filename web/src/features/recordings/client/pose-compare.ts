// Side by side: the poses a recording was captured with (left) and the poses the
// current core and model compute from its raw packets (right), on two avatars that play
// in step, on the recording's clock, with one play button and one position slider.
import { h, setText } from '../../../commons/dom';
import { t } from '../../../i18n';
import type { AvatarScene } from '../../viewer/render/avatar-scene';
import { sceneInElement } from '../../viewer/client/scene-in-element';
import { ROOT_LEN, ROT_LEN, type PoseFrames } from '../shared/pose-frames';

/** Index of the last frame of `p` at or before `s` (seconds on its clock). */
function frameAt(p: PoseFrames, s: number): number {
  let lo = 0;
  let hi = p.count - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (p.timesS[mid]! <= s) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

export class PoseCompareView {
  readonly el: HTMLElement;
  readonly #scenes: AvatarScene[] = [];
  #raf = 0;

  /** `sides`: [recorded, re-processed] with their clock offsets (s) onto the recording's. */
  constructor(sides: [{ label: string; poses: PoseFrames; offsetS: number }, { label: string; poses: PoseFrames; offsetS: number }], avatarUrl: string) {
    const stages = sides.map(() => h('div', { class: 'avatar-stage compare-stage' }));
    const t0 = Math.max(...sides.map((s) => s.poses.timesS[0]! + s.offsetS));
    const t1 = Math.min(...sides.map((s) => s.poses.timesS[s.poses.count - 1]! + s.offsetS));
    const span = Math.max(0, t1 - t0);
    const seek = h('input', { type: 'range', min: 0, max: span, step: 0.01, value: 0, 'aria-label': t('rec-seek'), class: 'rec-seek' });
    const play = h('button', { type: 'button' }, t('rec-pause'));
    const clock = h('span', { class: 'rec-clock' }, '');
    this.el = h(
      'div',
      { class: 'pose-compare', 'data-testid': 'pose-compare' },
      h('div', { class: 'compare-row' }, ...sides.map((s, i) => h('figure', {}, stages[i]!, h('figcaption', {}, s.label)))),
      h('div', { class: 'button-row' }, play, seek, clock),
    );
    let position = 0;
    let playing = true;
    let last = performance.now();
    const draw = () => {
      sides.forEach((side, i) => {
        const scene = this.#scenes[i];
        if (!scene?.bones.length) return;
        const k = frameAt(side.poses, t0 + position - side.offsetS);
        scene.setPose(side.poses.rotWxyz, ROT_LEN * k, side.poses.rootM, ROOT_LEN * k);
        scene.render();
      });
      seek.value = String(position);
      setText(clock, `${position.toFixed(1)} / ${span.toFixed(1)} s`);
      this.el.dataset.position = String(position);
    };
    const tick = (now: number) => {
      if (playing) position = Math.min(span, position + (now - last) / 1000);
      last = now;
      if (position >= span) playing = false;
      play.textContent = playing ? t('rec-pause') : t('rec-play');
      draw();
      this.#raf = requestAnimationFrame(tick);
    };
    play.onclick = () => {
      if (!playing && position >= span) position = 0;
      playing = !playing;
    };
    seek.oninput = () => (position = Number(seek.value));
    // The stages must be in the document to have a size: build the scenes on the next frame.
    requestAnimationFrame(() => {
      for (const stage of stages) {
        const scene = sceneInElement(stage);
        this.#scenes.push(scene);
        void scene.loadBody(avatarUrl);
      }
      this.#raf = requestAnimationFrame(tick);
    });
  }

  dispose(): void {
    cancelAnimationFrame(this.#raf);
    for (const s of this.#scenes) s.dispose();
    this.el.remove();
  }
}
