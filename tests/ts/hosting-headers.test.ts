// The hosting configs carry exactly the headers of web/security-headers.json (the one
// list): public/_headers (Netlify, Cloudflare Pages), netlify.toml, vercel.json, and the
// nginx and Caddy blocks of docs/deploy.md. The preview server and the service worker
// are checked on the wire by tests/browser/hosting.test.mjs.
import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import headers from '../../web/security-headers.json';

const root = new URL('../../', import.meta.url);
const read = (p: string) => readFileSync(new URL(p, root), 'utf8');
const want = { ...headers.security, ...headers.isolation };

/** The fenced code block of `lang` in docs/deploy.md. */
function block(lang: string): string {
  const m = read('docs/deploy.md').match(new RegExp('```' + lang + '\\n([\\s\\S]*?)```'));
  if (!m) throw new Error(`docs/deploy.md has no ${lang} block`);
  return m[1]!;
}

describe('hosting configs', () => {
  it('the CSP runs code of this origin only, fetches only what links and the local relay need, and allows no framing', () => {
    const csp = headers.security['Content-Security-Policy'];
    const directive = (name: string) => csp.split(';').map((d) => d.trim()).find((d) => d.startsWith(`${name} `)) ?? '';
    expect(csp).toContain("default-src 'self'");
    expect(directive('script-src')).toBe("script-src 'self' 'wasm-unsafe-eval'");
    expect(directive('worker-src')).toBe("worker-src 'self'");
    expect(csp).toContain("frame-ancestors 'none'");
    expect(csp).not.toMatch(/unsafe-inline|\*\.|'unsafe-eval'/);
    // Only connect-src reaches other origins: ?session= links (HTTPS with CORS, or this
    // computer) and the relay's WebSocket on this computer.
    for (const d of csp.split(';').map((x) => x.trim()).filter((x) => !x.startsWith('connect-src '))) expect(d).not.toMatch(/https?:|ws:/);
    expect(directive('connect-src')).toBe("connect-src 'self' blob: data: https: http://127.0.0.1:* http://localhost:* ws://127.0.0.1:* ws://localhost:*");
    expect(headers.security['X-Content-Type-Options']).toBe('nosniff');
    expect(headers.security['Referrer-Policy']).toBe('no-referrer');
  });

  it('public/_headers', () => {
    const lines = read('public/_headers').split('\n').filter((l) => l && !l.startsWith('#'));
    expect(lines[0]).toBe('/*');
    const got = Object.fromEntries(lines.slice(1).map((l) => l.trim().split(/: (.*)/s).slice(0, 2)));
    expect(got).toEqual(want);
  });

  it('netlify.toml', () => {
    const text = read('netlify.toml');
    expect(text).toMatch(/publish = "web\/dist"/);
    const got = Object.fromEntries([...text.matchAll(/^\s+([\w-]+) = "(.*)"$/gm)].filter((m) => m[1] !== 'command' && m[1] !== 'publish' && m[1] !== 'for').map((m) => [m[1], m[2]]));
    expect(got).toEqual(want);
  });

  it('vercel.json', () => {
    const v = JSON.parse(read('vercel.json')) as { outputDirectory: string; headers: { source: string; headers: { key: string; value: string }[] }[] };
    expect(v.outputDirectory).toBe('web/dist');
    expect(v.headers).toHaveLength(1);
    expect(v.headers[0]!.source).toBe('/(.*)');
    expect(Object.fromEntries(v.headers[0]!.headers.map((h) => [h.key, h.value]))).toEqual(want);
  });

  it('nginx and Caddy in docs/deploy.md', () => {
    const nginx = Object.fromEntries([...block('nginx').matchAll(/add_header ([\w-]+) "(.*)" always;/g)].map((m) => [m[1], m[2]]));
    expect(nginx).toEqual(want);
    const caddyHeaders = block('caddy').match(/header \{\n([\s\S]*?)\n\s*\}/)![1]!;
    const caddy = Object.fromEntries([...caddyHeaders.matchAll(/^\s+([\w-]+) "(.*)"$/gm)].map((m) => [m[1], m[2]]));
    expect(caddy).toEqual(want);
  });
});
