// Entry point of web/viewer.html: the avatar playing a mocap clip with its virtual
// sensors (docs/viewer.md). `?frame=N` pins frame N, `?tpose=1` shows the rest pose.
// Tests reach the viewer through `window.__viewer`.
import './viewer.css';
import { ClipViewer } from './features/viewer/client/clip-viewer';

declare global {
  interface Window {
    __viewer?: {
      ready: Promise<void>;
      readonly frame: number;
      joints(): [number, number, number][];
      boneNames(): string[];
      meshBox(): { min: [number, number, number]; max: [number, number, number] };
      viewer: ClipViewer;
    };
  }
}

const el = <T extends HTMLElement>(id: string) => {
  const e = document.getElementById(id);
  if (!e) throw new Error(`viewer.html has no #${id}`);
  return e as T;
};
const stage = el('stage');
const play = el<HTMLButtonElement>('play');
const slider = el<HTMLInputElement>('slider');
const label = el<HTMLOutputElement>('label');
const title = el('title');

const params = new URLSearchParams(location.search);
const base = import.meta.env.BASE_URL;
const viewer = new ClipViewer(stage);

const ready = viewer.load(`${base}avatar/body.glb`, `${base}viewer/${params.get('clip') ?? 'cmu-02_01'}.json`).then(() => {
  const clip = viewer.clip!;
  title.textContent = `${clip.title} — ${clip.frames.length} frames at ${clip.fps} fps`;
  slider.max = String(clip.frames.length - 1);
  viewer.onFrame((k) => {
    if (k >= 0) slider.value = String(k);
    label.value = k < 0 ? 'T-pose' : `${k + 1} / ${clip.frames.length}`;
  });
  const pinned = params.get('frame');
  if (params.get('tpose') === '1') viewer.showRestPose();
  else if (pinned !== null) viewer.setFrame(Number(pinned));
  else {
    viewer.setFrame(0);
    viewer.play();
  }
  play.textContent = viewer.playing ? 'Pause' : 'Play';
});
ready.catch((e: unknown) => {
  title.textContent = `Could not load the viewer: ${e instanceof Error ? e.message : String(e)}`;
  console.error(e);
});

play.addEventListener('click', () => {
  if (viewer.playing) viewer.pause();
  else viewer.play();
  play.textContent = viewer.playing ? 'Pause' : 'Play';
});
slider.addEventListener('input', () => {
  viewer.pause();
  play.textContent = 'Play';
  viewer.setFrame(Number(slider.value));
});

window.__viewer = {
  ready,
  get frame() {
    return viewer.frame;
  },
  joints: () => viewer.joints(),
  boneNames: () => viewer.boneNames(),
  meshBox: () => viewer.meshBox(),
  viewer,
};
