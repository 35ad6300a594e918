// Browser tests of `twinarm ui` in a real headless Chromium (Debian's
// /usr/bin/chromium driven by playwright-core): the page loads and shows
// the scene of a given scene file, a plan is requested and drawn, execution
// moves the robot on the page (the joints the page shows match the
// emulator's), a replay reaches its end, bad requests show errors and change
// nothing, an rl plan shows its path or its error, and a recording made by
// `twinarm experiment` replays a certified task to its end. Screenshots go
// to target/ui-test/ (ui-plan.png: the repaired plan drawn; ui.png: the
// page at the end).
//
// Usage: node ui/tests/browser.mjs [path/to/twinarm]   (default target/debug/twinarm)
// Environment: CHROMIUM (default /usr/bin/chromium).
import { spawn, spawnSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, rmSync, rmdirSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { createRequire } from 'node:module';

const here = dirname(fileURLToPath(import.meta.url));
const root = resolve(here, '../..');
const require = createRequire(join(root, 'ui/web/package.json'));
const { chromium } = require('playwright-core');

const bin = resolve(process.argv[2] || join(root, 'target/debug/twinarm'));
const chromiumPath = process.env.CHROMIUM || '/usr/bin/chromium';
const out = join(root, 'target/ui-test');
mkdirSync(out, { recursive: true });
const recordPath = join(out, 'session.recording.json');
rmSync(recordPath, { force: true });
const sceneFile = join(here, 'scene.json');
const experimentRecord = join(out, 'experiment.recording.json');
rmSync(experimentRecord, { force: true });

// a recording of the experiment (group 1, adaptive), made with the binary under test before the page starts
function makeExperimentRecording() {
  const r = spawnSync(bin, ['experiment', '--groups', '1', '--method', 'adaptive', '--record', experimentRecord], {
    cwd: root,
    encoding: 'utf8',
    timeout: 600000,
  });
  if (r.status !== 0) {
    throw new Error(`twinarm experiment --record exited with ${r.status}: ${r.stderr || r.error}`);
  }
}

const results = [];
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function check(name, f) {
  try {
    await f();
    results.push([name, true]);
    console.log(`ok   ${name}`);
  } catch (e) {
    results.push([name, false]);
    console.log(`FAIL ${name}: ${e && e.stack ? e.stack : e}`);
  }
}

function assert(cond, msg) {
  if (!cond) throw new Error(msg);
}

// polls `f` (in the page) until it returns a truthy value; bounded by `limitMs`
async function until(page, what, f, arg, limitMs = 90000) {
  const t0 = Date.now();
  for (;;) {
    const v = await page.evaluate(f, arg);
    if (v) return v;
    if (Date.now() - t0 > limitMs) throw new Error(`gave up waiting for ${what}`);
    await sleep(100);
  }
}

function startServer() {
  return new Promise((resolveStart, reject) => {
    if (!existsSync(bin)) reject(new Error(`${bin} is missing: build it first (cargo build -p twinarm-host)`));
    const child = spawn(bin, ['ui', '--addr', '127.0.0.1:0', '--scene', sceneFile, '--record', recordPath], {
      cwd: root,
      stdio: ['ignore', 'pipe', 'inherit'],
    });
    let buf = '';
    const timer = setTimeout(() => reject(new Error('twinarm ui did not print its address within 60 s')), 60000);
    child.stdout.on('data', (d) => {
      buf += d.toString();
      const nl = buf.indexOf('\n');
      if (nl >= 0) {
        clearTimeout(timer);
        try {
          resolveStart({ child, ready: JSON.parse(buf.slice(0, nl)) });
        } catch (e) {
          reject(new Error(`twinarm ui printed ${buf.slice(0, nl)}: ${e}`));
        }
      }
    });
    child.on('exit', (code) => reject(new Error(`twinarm ui exited with ${code}`)));
  });
}

const maxAbs = (a, b) => Math.max(...a.map((x, i) => Math.abs(x - b[i])));

let server;
let context;
const profile = mkdtempSync(join(tmpdir(), 'twinarm-chromium-'));
try {
  makeExperimentRecording();
  server = await startServer();
  console.log(`twinarm ui at ${server.ready.url}`);
  context = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumPath,
    headless: true,
    viewport: { width: 1400, height: 900 },
    args: [
      '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
      '--disable-sync', '--no-first-run', '--enable-unsafe-swiftshader',
    ],
  });
  const page = context.pages()[0] || (await context.newPage());
  page.on('pageerror', (e) => console.log(`page error: ${e}`));
  await page.goto(server.ready.url);

  await check('the page loads and shows the scene of the given scene file (4 cubes, 2 obstacles)', async () => {
    await until(page, 'the scene', () => document.getElementById('scene-label').dataset.cubes);
    const d = await page.evaluate(() => ({ ...document.getElementById('scene-label').dataset, counts: window.twinarm.counts() }));
    assert(d.cubes === '4' && d.obstacles === '2', `scene label says ${d.cubes} cubes, ${d.obstacles} obstacles`);
    assert(d.counts.cubes === 4 && d.counts.obstacles === 2, `3D view has ${JSON.stringify(d.counts)}`);
    const cubes = await page.$$eval('#cube option', (os) => os.map((o) => o.value));
    assert(cubes.join(',') === '0,1,2,6', `cube picker offers ${cubes}`);
  });

  await check("the page's forward kinematics puts the TCP where the host's does", async () => {
    const s = await until(page, 'a robot state', () => {
      const l = window.twinarm.live();
      const t = window.twinarm.displayedTcp();
      return l && l.tcp_m && t ? { server: l.tcp_m, page: t, joints: l.joints, shown: window.twinarm.displayedJoints() } : null;
    });
    assert(maxAbs(s.joints, s.shown) < 1e-9, 'the page shows other joints than the state it got');
    assert(maxAbs(s.server, s.page) < 1e-4, `TCP host ${s.server} vs page ${s.page}`);
  });

  await check('bad requests show clear errors and change nothing', async () => {
    const before = await page.evaluate(() => window.twinarm.errors().length);
    await page.evaluate(() => window.twinarm.sendRaw('{this is not json'));
    await page.evaluate(() => window.twinarm.request('plan', { cube: 42, method: 'ik' }));
    await page.evaluate(() => window.twinarm.request('execute'));
    await page.evaluate(() => window.twinarm.request('plan', { cube: 0, method: 'teleport' }));
    const errs = await until(page, 'four errors', (n) => {
      const e = window.twinarm.errors();
      return e.length >= n + 4 ? e.slice(n) : null;
    }, before);
    const all = errs.join('\n');
    assert(/malformed JSON/.test(all), `no malformed-JSON error in ${all}`);
    assert(/unknown cube 42: the scene has cubes \[0, 1, 2, 6\]/.test(all), `no unknown-cube error in ${all}`);
    assert(/nothing to execute/.test(all), `no nothing-to-execute error in ${all}`);
    assert(/teleport/.test(all), `no unknown-method error in ${all}`);
    const shown = await page.$$eval('#faults li', (l) => l.map((x) => x.textContent).join('\n'));
    assert(/unknown cube 42/.test(shown), 'the unknown-cube error is not on the page');
    const d = await page.evaluate(() => document.getElementById('scene-label').dataset.cubes);
    assert(d === '4', `the scene changed to ${d} cubes`);
  });

  await check('an rl plan shows its path or its own error', async () => {
    const offered = await page.$eval('#method option[value="rl"]', (o) => o.textContent);
    assert(offered === 'rl', `the rl method is offered as "${offered}"`);
    await page.selectOption('#method', 'rl');
    await page.selectOption('#cube', '0');
    await page.evaluate(() => { delete document.getElementById('plan-info').dataset.result; });
    await page.click('#plan');
    const result = await until(page, 'the rl plan', () => document.getElementById('plan-info').dataset.result, null, 300000);
    const d = await page.evaluate(() => ({ text: document.getElementById('plan-info').textContent, n: window.twinarm.counts(), dis: document.getElementById('execute').disabled }));
    assert(/^rl cube 0/.test(d.text), `the plan shown is not the rl one: ${d.text}`);
    if (result === 'not_planned') {
      assert(/not planned: rl: \S/.test(d.text), `no rl error shown: ${d.text}`);
      assert(d.dis, 'execute is enabled without a plan');
    } else {
      assert(d.n.ikSegments + d.n.policySegments >= 1, `the rl path is not drawn: ${JSON.stringify(d.n)}`);
      assert(d.dis === (result !== 'certified'), `execute enabled: ${!d.dis} for a ${result} plan`);
    }
    console.log(`     rl plan: ${d.text}`);
  });

  await check('a colliding IK path is drawn with its collision marked and cannot be executed', async () => {
    await page.selectOption('#method', 'ik');
    await page.selectOption('#cube', '1');
    // the rl plan before left its marks: wait for this plan's
    await page.evaluate(() => { delete document.getElementById('plan-info').dataset.certified; });
    await page.click('#plan');
    await until(page, 'the plan', () => document.getElementById('plan-info').dataset.certified);
    const d = await page.evaluate(() => ({ c: document.getElementById('plan-info').dataset.certified, n: window.twinarm.counts(), dis: document.getElementById('execute').disabled }));
    assert(d.c === 'no', 'cube 1 from home should collide with the IK method');
    assert(d.n.collisions >= 1 && d.n.ikSegments >= 1, `drawn: ${JSON.stringify(d.n)}`);
    assert(d.dis, 'execute is enabled for a colliding plan');
  });

  await check('a generated group loads from the scene picker', async () => {
    await page.selectOption('#scene-source', 'group');
    await page.fill('#scene-arg', '22');
    await page.click('#scene-load');
    await until(page, 'group 22', () => /group 22/.test(document.getElementById('scene-label').textContent));
    const n = await page.evaluate(() => document.getElementById('scene-label').dataset.cubes);
    assert(n === '7', `group 22 shows ${n} cubes`);
  });

  await check('an adaptive plan is drawn: IK part, repaired part, the IK collision marked; certified', async () => {
    // group 22, cube 6 from the home pose: the IK approach collides, no
    // grasp's IK path is clear by IK alone, the policy repairs it
    await page.selectOption('#method', 'adaptive');
    await page.selectOption('#cube', '6');
    await page.evaluate(() => { delete document.getElementById('plan-info').dataset.certified; });
    await page.click('#plan');
    await until(page, 'the plan', () => document.getElementById('plan-info').dataset.certified);
    const p = await page.evaluate(() => ({ c: document.getElementById('plan-info').dataset.certified, n: window.twinarm.counts(), dis: document.getElementById('execute').disabled, text: document.getElementById('plan-info').textContent }));
    assert(p.c === 'yes', `group 22 cube 6 should be certified: ${p.text}`);
    assert(p.n.ikSegments >= 1 && p.n.policySegments >= 1, `drawn: ${JSON.stringify(p.n)}`);
    assert(p.n.ikBad === 1 && p.n.collisions >= 1, `the IK path and its collision are not drawn: ${JSON.stringify(p.n)}`);
    assert(!p.dis, 'execute stays disabled for a certified plan');
    await page.screenshot({ path: join(out, 'ui-plan.png') });
  });

  await check("execution moves the robot on the page and ends where the emulator's joints are", async () => {
    const start = await page.evaluate(() => window.twinarm.displayedJoints());
    await page.click('#execute');
    await until(page, 'the motion to start', () => window.twinarm.live() && window.twinarm.live().controller === 'running');
    await sleep(700);
    const mid = await page.evaluate(() => window.twinarm.displayedJoints());
    assert(maxAbs(start, mid) > 0.01, `the robot on the page did not move (${maxAbs(start, mid)} rad)`);
    // a second execute while the motion runs is refused
    await page.evaluate(() => window.twinarm.request('execute'));
    await until(page, 'the busy error', () => window.twinarm.errors().some((e) => /a motion is running/.test(e)));
    await until(page, 'the end of the motion', () => document.getElementById('plan-info').dataset.executed === 'yes', null, 180000);
    await sleep(600); // an idle state push after the end
    const r = await page.evaluate(async () => {
      const s = await window.twinarm.request('state');
      return { emulator: s.emulator_joints, shown: window.twinarm.displayedJoints(), errors: window.twinarm.errors() };
    });
    assert(r.emulator, 'no emulator joints in the state reply');
    const e = maxAbs(r.emulator, r.shown);
    assert(e < 2e-3, `page shows ${r.shown}, emulator is at ${r.emulator} (${e} rad apart)`);
    assert(!r.errors.some((x) => /^execution:/.test(x)), `execution faults: ${r.errors}`);
    const cubes = await page.evaluate(() => document.getElementById('scene-label').dataset.cubes);
    assert(cubes === '6', `the placed cube is still on the table (${cubes} cubes)`);
  });

  await check('a replay of the recording reaches its end', async () => {
    await page.fill('#replay-path', recordPath);
    await page.click('#replay-load');
    await until(page, 'the recording', () => window.twinarm.replay());
    // the executed task
    const idx = await page.$$eval('#replay-task option', (os) => (os.find((o) => /executed/.test(o.textContent)) || {}).value);
    assert(idx !== undefined, 'the recording has no executed task');
    await page.selectOption('#replay-task', idx);
    const r0 = await page.evaluate(() => window.twinarm.replay());
    assert(r0.source === 'executed' && r0.frames > 10 && !r0.ended, `replay ${JSON.stringify(r0)}`);
    await page.click('#replay-play');
    await until(page, 'the end of the replay', () => document.getElementById('replay-info').dataset.ended === 'yes', null, 180000);
    const r1 = await page.evaluate(() => window.twinarm.replay());
    assert(r1.ended && r1.index === r1.frames - 1, `replay ${JSON.stringify(r1)}`);
  });

  await check("a recording of `twinarm experiment` replays a certified task to its end", async () => {
    await page.fill('#replay-path', experimentRecord);
    await page.click('#replay-load');
    await until(page, 'the experiment recording', () => /replay: experiment recording/.test(document.getElementById('scene-label').textContent));
    const opts = await page.$$eval('#replay-task option', (os) => os.map((o) => ({ value: o.value, result: o.dataset.result, text: o.textContent })));
    assert(opts.length >= 1 && opts.every((o) => /group 1/.test(o.text)), `tasks offered: ${JSON.stringify(opts)}`);
    const certified = opts.find((o) => o.result === 'certified');
    assert(certified, `no certified task offered: ${JSON.stringify(opts)}`);
    await page.selectOption('#replay-task', certified.value);
    const r0 = await page.evaluate(() => window.twinarm.replay());
    assert(r0.source === 'planned' && r0.frames > 10 && !r0.ended, `replay ${JSON.stringify(r0)}`);
    const tasks = await page.evaluate(() => document.getElementById('experiment').dataset.tasks);
    assert(tasks === '7', `the recording's experiment summary shows ${tasks} tasks`);
    await page.click('#replay-play');
    await until(page, 'the end of the replay', () => document.getElementById('replay-info').dataset.ended === 'yes', null, 180000);
    const r1 = await page.evaluate(() => window.twinarm.replay());
    assert(r1.ended && r1.index === r1.frames - 1, `replay ${JSON.stringify(r1)}`);
  });

  await check('the experiment table is shown', async () => {
    await page.selectOption('#exp-method', 'ik');
    await page.fill('#exp-groups', '1');
    await page.click('#exp-run');
    await until(page, 'the table', () => document.getElementById('experiment').dataset.tasks === '7');
    const rows = await page.$$eval('#experiment table tr', (r) => r.length);
    assert(rows >= 2, `the table has ${rows} rows`);
    // it left a recording (in recordings/ of the server's directory), offered for replay
    const rec = await page.evaluate(() => document.getElementById('experiment').dataset.recording);
    assert(/^recordings\/experiment-g1-1-seed1-ik-\d+(-\d+)?\.json$/.test(rec), `the experiment's recording: "${rec}"`);
    const file = join(root, rec);
    try {
      assert(existsSync(file), `${file} is missing`);
      assert((await page.inputValue('#replay-path')) === rec, 'the recording is not offered for replay');
      await page.click('#replay-load');
      // the ik experiment's tasks (the recording replayed before was an adaptive one)
      await until(page, 'its replay', () => [...document.querySelectorAll('#replay-task option')].some((o) => /: ik cube/.test(o.textContent)));
    } finally {
      rmSync(file, { force: true });
      try { rmdirSync(join(root, 'recordings')); } catch { /* not empty, or not there: left alone */ }
    }
  });

  await page.screenshot({ path: join(out, 'ui.png') });
  console.log(`screenshot: ${join(out, 'ui.png')}`);
} catch (e) {
  results.push(['set-up', false]);
  console.log(`FAIL set-up: ${e && e.stack ? e.stack : e}`);
} finally {
  if (context) await context.close().catch(() => {});
  if (server) server.child.kill('SIGTERM');
  rmSync(profile, { recursive: true, force: true });
}
const passed = results.filter((r) => r[1]).length;
const failed = results.length - passed;
console.log(`browser: ${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
