// The README's picture of the page: `twinarm ui` on standard group 1, one
// task planned with the IK method, in headless Chromium (playwright-core, as
// browser.mjs). Usage: node ui/tests/screenshot.mjs PATH/TO/twinarm [OUT.png]
// (default docs/page.png). Environment: CHROMIUM (default /usr/bin/chromium).
import { spawn } from 'node:child_process';
import { mkdtempSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const require = createRequire(join(here, '../web/package.json'));
const { chromium } = require('playwright-core');
const bin = process.argv[2];
const out = process.argv[3] || join(here, '../../docs/page.png');
if (!bin) {
  console.error('usage: node ui/tests/screenshot.mjs PATH/TO/twinarm [OUT.png]');
  process.exit(2);
}
const child = spawn(bin, ['ui', '--addr', '127.0.0.1:0'], { stdio: ['ignore', 'pipe', 'inherit'] });
const ready = await new Promise((resolve, reject) => {
  let text = '';
  child.stdout.on('data', (d) => {
    text += d;
    const line = text.split('\n').find((l) => l.startsWith('{'));
    if (line) resolve(JSON.parse(line));
  });
  child.on('exit', (c) => reject(new Error(`twinarm ui ended with ${c}`)));
});
const context = await chromium.launchPersistentContext(mkdtempSync(join(tmpdir(), 'twinarm-shot-')), {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1400, height: 900 },
  args: ['--no-sandbox', '--disable-gpu', '--no-first-run', '--enable-unsafe-swiftshader'],
});
try {
  const page = context.pages()[0] || (await context.newPage());
  await page.goto(ready.url);
  await page.waitForFunction(() => document.getElementById('scene-label').dataset.cubes, null, { timeout: 60000 });
  await page.selectOption('#method', 'ik');
  await page.click('#plan');
  await page.waitForFunction(() => document.getElementById('plan-info').dataset.certified, null, { timeout: 60000 });
  await page.waitForTimeout(500);
  await page.screenshot({ path: out });
  console.log(`screenshot: ${out}`);
} finally {
  await context.close();
  child.kill();
}
