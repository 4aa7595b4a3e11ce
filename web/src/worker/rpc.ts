// Worker side of the bridge: runs the requested method of `api` and posts back its value
// (typed arrays transferred) or its error.
import { transferablesOf, type RpcRequest, type RpcResponse } from '../shared/rpc-messages';

type Api = Record<string, (...args: never[]) => unknown>;

/**
 * Serves `api` to the page. Requests run one at a time, in order (the bridge posts them at
 * once), except the methods named in `unordered`: those touch no session state and start
 * as soon as they arrive, so that e.g. reading the demo's stream does not wait behind an
 * `open` that is fetching the pose model.
 */
export function expose(
  api: Api,
  scope: DedicatedWorkerGlobalScope = self as unknown as DedicatedWorkerGlobalScope,
  unordered: readonly string[] = [],
): void {
  let chain: Promise<void> = Promise.resolve();
  scope.addEventListener('message', (event: MessageEvent<RpcRequest>) => {
    const { id, method, args } = event.data;
    const run = async () => {
      let response: RpcResponse;
      try {
        const fn = api[method];
        if (!fn) throw new Error(`pipeline worker: no method ${method}`);
        const value = await (fn as (...a: unknown[]) => unknown)(...args);
        response = { id, ok: true, value };
      } catch (e) {
        const err = e instanceof Error ? e : new Error(String(e));
        response = { id, ok: false, error: { name: err.name, message: err.message, code: (err as { code?: string }).code } };
      }
      scope.postMessage(response, transferablesOf(response.ok ? response.value : undefined));
    };
    if (unordered.includes(method)) void run();
    else chain = chain.then(run);
  });
}
