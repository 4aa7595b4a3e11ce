// Entry of the avatar worker: the live avatar's scene and render loop
// (features/viewer/render/avatar-host.ts), drawing into the page's canvas.
import { AvatarHost } from '../features/viewer/render/avatar-host';
import type { ToAvatar } from '../features/viewer/shared/avatar-messages';

const scope = self as unknown as DedicatedWorkerGlobalScope;
const host = new AvatarHost((message, transfer = []) => scope.postMessage(message, transfer));
scope.addEventListener('message', (event: MessageEvent<ToAvatar>) => void host.handle(event.data));
