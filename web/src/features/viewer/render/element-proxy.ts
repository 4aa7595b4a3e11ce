// A stand-in for the canvas element inside the avatar worker: OrbitControls listens to an
// element for pointer and wheel events, reads its size and captures the pointer. The page
// forwards those events (client/live-avatar.ts) and they are dispatched here. three.js
// documents driving its controls from a worker this way; it ships no such class.
import * as THREE from 'three';
import type { PointerFields, StageSize } from '../shared/avatar-messages';

type ProxyEvents = Record<PointerFields['type'] | 'keydown' | 'keyup', object>;

export class ElementProxy extends THREE.EventDispatcher<ProxyEvents> {
  /** OrbitControls sets cursor and touch-action here; the page's canvas has its own. */
  readonly style: Record<string, string> = {};
  clientWidth = 1;
  clientHeight = 1;
  #left = 0;
  #top = 0;
  /** OrbitControls adds its move and key listeners to the element's document. */
  get ownerDocument(): this {
    return this;
  }

  resize(size: StageSize): void {
    this.clientWidth = size.width;
    this.clientHeight = size.height;
    this.#left = size.left;
    this.#top = size.top;
  }

  getBoundingClientRect(): { left: number; top: number; width: number; height: number; right: number; bottom: number; x: number; y: number } {
    const [left, top, width, height] = [this.#left, this.#top, this.clientWidth, this.clientHeight];
    return { left, top, width, height, right: left + width, bottom: top + height, x: left, y: top };
  }

  getRootNode(): this {
    return this;
  }

  /** The page captured the pointer already (its canvas gets the moves). */
  setPointerCapture(): void {}
  releasePointerCapture(): void {}

  /** Hands a forwarded event to the listeners (the page called preventDefault already). */
  dispatchPointer(fields: PointerFields): void {
    this.dispatchEvent({ ...fields, preventDefault() {}, stopPropagation() {} } as never);
  }
}
