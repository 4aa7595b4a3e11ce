// An AvatarScene on the page: drawn into a canvas appended to `container`, sized with it
// (the clip viewer and the re-process comparison; the live view draws in a worker).
import { AvatarScene } from '../render/avatar-scene';

/** `preserveDrawingBuffer`: keep the last frame readable (the viewer page's pixel tests). */
export function sceneInElement(container: HTMLElement, opts: { lite?: boolean; preserveDrawingBuffer?: boolean } = {}): AvatarScene {
  const canvas = document.createElement('canvas');
  container.appendChild(canvas);
  const scene = new AvatarScene(canvas, canvas, opts);
  const resize = () => scene.setSize(container.clientWidth, container.clientHeight, window.devicePixelRatio);
  const observer = new ResizeObserver(resize);
  observer.observe(container);
  resize();
  scene.onDispose = () => {
    observer.disconnect();
    canvas.remove();
  };
  return scene;
}
