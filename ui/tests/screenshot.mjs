// The README's picture of the page (docs/page.png): generated group 22,
// cube 6 planned with the adaptive method from the home pose (the IK part,
// the span the policy repaired, the IK path that collided, dashed, and its
// collision), the ghost arm halfway along the plan. `pagePicture` takes it
// on a page of `twinarm ui` with the arm at home; the browser tests call it
// (`node ui/tests/browser.mjs target/debug/twinarm --docs` refreshes
// docs/page.png), and run alone this file starts its own `twinarm ui`:
//
//   node ui/tests/screenshot.mjs PATH/TO/twinarm [OUT.png]   (default docs/page.png)
//
// Environment: CHROMIUM (default /usr/bin/chromium).
import { spawn } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
export const DOCS_PICTURE = resolve(here, '../../docs/page.png');

// waits (bounded) until `f` is true in the page
async function until(page, what, f, arg, limitMs) {
  try {
    await page.waitForFunction(f, arg, { timeout: limitMs, polling: 100 });
  } catch (e) {
    throw new Error(`the picture: gave up waiting for ${what} (${e.message.split('\n')[0]})`);
  }
}

// Puts the page in the picture's state and writes the screenshot to `out`;
// returns what the picture shows (the plan's text and what is drawn).
export async function pagePicture(page, out) {
  // the error list of what ran before (the tests' bad requests) is not the picture's
  await page.click('#errors-clear');
  await page.selectOption('#scene-source', 'group');
  await page.fill('#scene-arg', '22');
  await page.click('#scene-load');
  await until(page, 'group 22', () => /group 22/.test(document.getElementById('scene-label').textContent), null, 60000);
  await page.selectOption('#method', 'adaptive');
  await page.selectOption('#cube', '6');
  await page.evaluate(() => { delete document.getElementById('plan-info').dataset.certified; });
  await page.click('#plan');
  await until(page, 'the plan', () => document.getElementById('plan-info').dataset.certified, null, 300000);
  const shown = await page.evaluate(() => ({
    certified: document.getElementById('plan-info').dataset.certified,
    text: document.getElementById('plan-info').textContent,
    counts: window.twinarm.counts(),
  }));
  if (shown.certified !== 'yes' || shown.counts.policySegments < 1 || shown.counts.ikBad !== 1) {
    throw new Error(`the picture's plan is not a certified repaired one: ${JSON.stringify(shown)}`);
  }
  // the arm's hulls in, the ghost halfway along the plan, the default view, drawn
  await until(page, 'the link hulls', () => window.twinarm.robotMeshes().links.every((l) => l.hullMeshes === 1), null, 60000);
  const r = await page.evaluate(() => {
    const n = window.twinarm.renders();
    const s = document.getElementById('preview-slider');
    s.value = Math.floor(Number(s.max) / 2);
    s.dispatchEvent(new Event('input'));
    window.twinarm.view('iso');
    return n;
  });
  await until(page, 'a redraw', (n) => window.twinarm.renders() > n, r, 10000);
  await page.waitForTimeout(300);
  await page.screenshot({ path: out });
  return shown;
}

async function main() {
  const require = createRequire(join(here, '../web/package.json'));
  const { chromium } = require('playwright-core');
  const bin = process.argv[2];
  const out = resolve(process.argv[3] || DOCS_PICTURE);
  if (!bin) {
    console.error('usage: node ui/tests/screenshot.mjs PATH/TO/twinarm [OUT.png]');
    process.exit(2);
  }
  const child = spawn(resolve(bin), ['ui', '--addr', '127.0.0.1:0'], { stdio: ['ignore', 'pipe', 'inherit'] });
  const ready = await new Promise((res, rej) => {
    let text = '';
    child.stdout.on('data', (d) => {
      text += d;
      const line = text.split('\n').find((l) => l.startsWith('{'));
      if (line) res(JSON.parse(line));
    });
    child.on('exit', (c) => rej(new Error(`twinarm ui ended with ${c}`)));
  });
  const profile = mkdtempSync(join(tmpdir(), 'twinarm-shot-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    viewport: { width: 1400, height: 900 },
    args: ['--no-sandbox', '--disable-gpu', '--no-first-run', '--enable-unsafe-swiftshader'],
  });
  try {
    const page = context.pages()[0] || (await context.newPage());
    await page.goto(ready.url);
    await until(page, 'the scene', () => document.getElementById('scene-label').dataset.cubes, null, 60000);
    const shown = await pagePicture(page, out);
    console.log(`screenshot: ${out} (${shown.text})`);
  } finally {
    await context.close();
    child.kill();
    rmSync(profile, { recursive: true, force: true });
  }
}

if (process.argv[1] && import.meta.url === pathToFileURL(resolve(process.argv[1])).href) await main();
