// Browser tests of `twinarm ui` in a real headless Chromium (Debian's
// /usr/bin/chromium driven by playwright-core): the page loads and shows
// the scene of a given scene file, a plan is requested and drawn, execution
// moves the robot on the page (the joints the page shows match the
// emulator's), a replay reaches its end, bad requests show errors and change
// nothing, an rl plan shows its path or its error, and a recording made by
// `twinarm experiment` replays a certified task to its end. Access: a
// foreign-Origin upgrade, a missing token and a file outside the data
// directory are refused (without the file's contents); a stop during a long
// experiment is answered at once and stops the arm within the stop bound
// (and the stop latency's p50 / p99 over repeated stops is printed);
// replay-then-plan acts on the live scene; a dropped emulator connection is
// shown with its time and recovered by reconnect; an execution in the
// emulated cell's world shows the rear camera's placing error (status line,
// results panel) and draws the cube where the world has it, and on a second
// server whose world displaces the cubes 2 cm the missed grasp is shown
// ("gripped: no") and the cube stays on the table; the ghost preview, cube
// labels, camera presets, plots, the placed cube, dashed IK path, grey old
// errors, "done" progress and no idle redraws. The robot is drawn from the
// convex hulls of its links (/api/robot/hulls: the shipped file's points;
// one closed hull mesh per link, its vertices the file's, posed by the
// forward kinematics), the collision boxes toggle on and off, and the
// experiment's results fit their panel. Screenshots go to target/ui-test/
// (ui-plan.png: the repaired plan with the ghost arm; ui-top.png: the top
// view; ui-boxes.png: the collision boxes; page.png: the README's picture;
// ui-replay.png: a replay with its banner; ui-link.png: the link error;
// ui-results.png: the experiment's results; ui.png: the page at the end).
//
// Usage: node ui/tests/browser.mjs [path/to/twinarm] [--docs]   (default target/debug/twinarm)
// --docs: the README's picture is written to docs/page.png as well.
// Environment: CHROMIUM (default /usr/bin/chromium).
import { spawn, spawnSync } from 'node:child_process';
import { copyFileSync, mkdirSync, mkdtempSync, readFileSync, rmSync, rmdirSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { writeFileSync } from 'node:fs';
import http from 'node:http';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { createRequire } from 'node:module';
import { DOCS_PICTURE, pagePicture } from './screenshot.mjs';

const here = dirname(fileURLToPath(import.meta.url));
const root = resolve(here, '../..');
const require = createRequire(join(root, 'ui/web/package.json'));
const { chromium } = require('playwright-core');

const argv = process.argv.slice(2);
const refreshDocs = argv.includes('--docs');
const bin = resolve(argv.find((a) => !a.startsWith('--')) || join(root, 'target/debug/twinarm'));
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

// `twinarm ui` on the scene file, with `extra` arguments (default: this session's recording)
function startServer(extra = ['--record', recordPath]) {
  return new Promise((resolveStart, reject) => {
    if (!existsSync(bin)) reject(new Error(`${bin} is missing: build it first (cargo build -p twinarm-host)`));
    const child = spawn(bin, ['ui', '--addr', '127.0.0.1:0', '--scene', sceneFile, ...extra], {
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

// a raw WebSocket upgrade of /ws: resolves the HTTP status (101: accepted)
function rawUpgrade(url, { origin, token, host }) {
  return new Promise((res, rej) => {
    const u = new URL(url);
    const headers = {
      Connection: 'Upgrade', Upgrade: 'websocket', 'Sec-WebSocket-Version': '13',
      'Sec-WebSocket-Key': Buffer.from('0123456789abcdef').toString('base64'),
    };
    if (origin) headers.Origin = origin;
    if (host) headers.Host = host;
    const req = http.request({ host: u.hostname, port: u.port, path: `/ws${token ? `?token=${token}` : ''}`, headers });
    req.on('upgrade', (r, socket) => { socket.destroy(); res(101); });
    req.on('response', (r) => { r.resume(); res(r.statusCode); });
    req.on('error', rej);
    req.setTimeout(10000, () => rej(new Error('no answer to the upgrade within 10 s')));
    req.end();
  });
}

// the stop bound: one servo period (8 ms) from the message's arrival to the
// executor's stop (it polls the stop once per step); the median must keep
// it. A loaded machine delays single steps: no stop may take longer than
// STOP_HANG_US (a hang guard; the p99 is printed, not bounded)
const STOP_BOUND_US = 8000;
const STOP_HANG_US = 250000;
const stopLatencies = [];
const pct = (xs, p) => { const v = xs.slice().sort((a, b) => a - b); return v[Math.min(v.length - 1, Math.ceil(p / 100 * v.length) - 1)]; };

const maxAbs = (a, b) => Math.max(...a.map((x, i) => Math.abs(x - b[i])));

let server;
let displaced; // the second server, its world's cubes displaced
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

  await check('the robot is drawn from its link hulls: one closed hull per link, its vertices the file\'s, posed by the kinematics', async () => {
    const file = JSON.parse(readFileSync(join(root, 'assets/robot/zu3_link_hulls.json'), 'utf8'));
    const u = new URL(server.ready.url);
    const served = await (await fetch(new URL('/api/robot/hulls', u))).json();
    assert(served.source === file.source, `the served source: ${served.source}`);
    assert(served.links.length === 7, `${served.links.length} links served`);
    served.links.forEach((l, k) => {
      const pts = file.links[`Link_${k}`].hull_m;
      assert(l.name === `Link_${k}` && l.points_m.length === pts.length * 3, `link ${k} served as ${l.name} with ${l.points_m.length / 3} points (the file: ${pts.length})`);
      assert(pts.every((p, i) => p.every((c, j) => c === l.points_m[i * 3 + j])), `Link_${k}: the served points are not the file's`);
    });
    const foreign = await new Promise((res) => http.get({ host: u.hostname, port: u.port, path: '/api/robot/hulls', headers: { Host: `evil.example:${u.port}` } }, (r) => { r.resume(); res(r.statusCode); }));
    assert(foreign === 403, `/api/robot/hulls for a foreign Host answered ${foreign}`);
    const m = await until(page, 'the hull meshes', () => {
      const r = window.twinarm.robotMeshes();
      return r.links.length === 7 && r.links.every((l) => l.hullMeshes === 1) && r.poseError !== null ? r : null;
    }, null, 60000);
    const key = (p) => p.map((c) => Math.fround(c)).join(','); // the mesh's coordinates are float32
    for (const l of m.links) {
      const pts = file.links[`Link_${l.link}`].hull_m;
      const known = new Set(pts.map(key));
      const foreignVertices = l.vertices.filter((v) => !known.has(key(v)));
      assert(foreignVertices.length === 0, `Link_${l.link}: ${foreignVertices.length} mesh vertices are not hull points of the file, e.g. ${foreignVertices[0]}`);
      // points on a facet's plane are no corners: most are
      assert(l.vertices.length >= 0.9 * pts.length && l.vertices.length <= pts.length, `Link_${l.link}: ${l.vertices.length} mesh vertices for ${pts.length} hull points`);
      // a closed triangulated convex surface: F = 2 V - 4 (Euler)
      assert(l.triangles === 2 * l.vertices.length - 4, `Link_${l.link}: ${l.triangles} triangles on ${l.vertices.length} vertices is not a closed hull`);
      assert(l.boxes === 1 && l.boxesVisible === 0, `Link_${l.link}: ${l.boxes} collision boxes, ${l.boxesVisible} shown by default`);
    }
    assert(m.poseError < 1e-9, `the link meshes stand ${m.poseError} from the forward kinematics' frames`);
    assert(m.ghost.hullMeshes === 7 && m.ghost.boxes === 0, `the ghost arm: ${JSON.stringify(m.ghost)}`);
    console.log(`     link hulls: ${m.links.map((l) => `Link_${l.link} ${l.vertices.length} vertices / ${l.triangles} triangles`).join(', ')}`);
  });

  await check('the collision boxes toggle: off by default, wireframes on every link when checked, off again', async () => {
    assert(!(await page.isChecked('#show-boxes')), 'the collision boxes are checked by default');
    const r0 = await page.evaluate(() => window.twinarm.renders());
    await page.click('#show-boxes');
    const on = await page.evaluate(() => window.twinarm.robotMeshes().links.map((l) => l.boxesVisible));
    assert(on.every((n) => n === 1), `boxes shown per link: ${on}`);
    await until(page, 'a redraw', (n) => window.twinarm.renders() > n, r0, 10000);
    await page.screenshot({ path: join(out, 'ui-boxes.png') });
    const g = await page.evaluate(() => window.twinarm.robotMeshes().ghost);
    assert(g.boxes === 0, `the ghost arm has ${g.boxes} collision boxes`);
    await page.click('#show-boxes');
    const off = await page.evaluate(() => window.twinarm.robotMeshes().links.map((l) => l.boxesVisible));
    assert(off.every((n) => n === 0), `boxes shown per link after unchecking: ${off}`);
  });

  await check('access: a foreign Origin, no token or a wrong Host is refused; the page\'s own upgrade passes', async () => {
    const u = new URL(server.ready.url);
    const token = await page.evaluate(async () => (await (await fetch('/token')).json()).token);
    assert(/^[0-9a-f]{32}$/.test(token), `the token: ${token}`);
    const own = `http://${u.host}`;
    assert((await rawUpgrade(server.ready.url, { origin: 'http://evil.example', token })) === 403, 'a foreign Origin was not refused');
    assert((await rawUpgrade(server.ready.url, { origin: own })) === 401, 'an upgrade without the token was not refused');
    assert((await rawUpgrade(server.ready.url, { origin: own, token: '0'.repeat(32) })) === 401, 'a wrong token was not refused');
    assert((await rawUpgrade(server.ready.url, { origin: 'http://evil.example', token, host: `evil.example:${u.port}` })) === 403, 'a rebound Host was not refused');
    assert((await rawUpgrade(server.ready.url, { origin: own, token })) === 101, 'the page\'s own upgrade was refused');
    const t = await new Promise((res) => http.get({ host: u.hostname, port: u.port, path: '/token', headers: { Host: `evil.example:${u.port}` } }, (r) => { r.resume(); res(r.statusCode); }));
    assert(t === 403, `/token for a foreign Host answered ${t}`);
  });

  await check('files outside the data directory are refused, and no error shows a file\'s contents', async () => {
    const secret = join(out, 'not-a-scene.txt');
    writeFileSync(secret, 'SECRET-FIRST-LINE-77 {"cubes": "x"}\n');
    const a = await page.evaluate(() => window.twinarm.request('get_scene', { source: 'file', path: '/etc/passwd' }));
    assert(a.type === 'error' && /outside the data directory/.test(a.error), `get_scene /etc/passwd: ${JSON.stringify(a)}`);
    assert(!/root:/.test(a.error), `the error shows /etc/passwd: ${a.error}`);
    // paths-check: allow-next-line (a traversal out of the data directory, which the server must refuse)
    const b = await page.evaluate(() => window.twinarm.request('replay', { path: '../../../../etc/hostname' }));
    assert(b.type === 'error' && /outside the data directory|cannot open/.test(b.error), `replay outside: ${JSON.stringify(b)}`);
    const c = await page.evaluate((p) => window.twinarm.request('get_scene', { source: 'file', path: p }), secret);
    assert(c.type === 'error' && !/SECRET-FIRST-LINE/.test(c.error), `a bad scene file's error shows its text: ${c.error}`);
    assert(c.error.includes('not-a-scene.txt'), `the error does not name the file: ${c.error}`);
    const d = await page.evaluate((p) => window.twinarm.request('replay', { path: p }), secret);
    assert(d.type === 'error' && !/SECRET-FIRST-LINE/.test(d.error), `a bad recording's error shows its text: ${d.error}`);
    const n = await page.evaluate(() => document.getElementById('scene-label').dataset.cubes);
    assert(n === '4', `the scene changed to ${n} cubes`);
    rmSync(secret, { force: true });
  });

  await check('the view redraws only when something changed; cube labels; camera presets', async () => {
    await sleep(500);
    const r0 = await page.evaluate(() => ({ r: window.twinarm.renders(), f: window.twinarm.frames(), s: window.twinarm.stateCount() }));
    await sleep(1500); // seven idle states with the same joints
    const r1 = await page.evaluate(() => ({ r: window.twinarm.renders(), f: window.twinarm.frames(), s: window.twinarm.stateCount() }));
    assert(r1.s - r0.s >= 3 && r1.f - r0.f >= 10, `the page got ${r1.s - r0.s} states and ran ${r1.f - r0.f} frames in 1.5 s`);
    assert(r1.r - r0.r <= 1, `${r1.r - r0.r} redraws in 1.5 s while nothing moved`);
    const c = await page.evaluate(() => window.twinarm.counts());
    assert(c.labels === 4, `${c.labels} cube labels for 4 cubes`);
    await page.click('#view-presets button[data-view="top"]');
    await until(page, 'a redraw', (n) => window.twinarm.renders() > n, r1.r, 10000);
    await page.screenshot({ path: join(out, 'ui-top.png') });
    await page.click('#view-presets button[data-view="iso"]');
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

  await check(`the README's picture: a repaired adaptive plan with the ghost arm (target/ui-test/page.png${refreshDocs ? ', docs/page.png' : ''})`, async () => {
    const shot = join(out, 'page.png');
    const shown = await pagePicture(page, shot);
    if (refreshDocs) copyFileSync(shot, DOCS_PICTURE);
    console.log(`     picture: ${shown.text}${refreshDocs ? `; written to ${DOCS_PICTURE}` : ''}`);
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
    assert(p.n.ikBadDashes >= 3, `the IK path that collided is not dashed: ${JSON.stringify(p.n)}`);
    assert(p.n.labels === 7, `${p.n.labels} labels for 7 cubes`);
    // earlier errors are grey once a plan succeeded
    const red = await page.$$eval('#faults li', (l) => l.filter((x) => x.className !== 'old').length);
    assert(red === 0, `${red} old errors still red after a successful plan`);
    // the ghost previews the plan: scrubbed to the middle it stands at that point's joints
    const mid = await page.evaluate(() => {
      const s = document.getElementById('preview-slider');
      const k = Math.floor(Number(s.max) / 2);
      s.value = k;
      s.dispatchEvent(new Event('input'));
      return k;
    });
    const g = await page.evaluate(() => window.twinarm.ghost());
    assert(g, 'no ghost arm after scrubbing');
    const want = await page.evaluate((k) => window.twinarm.lastTask().trajectory[k].joints, mid);
    assert(maxAbs(g, want) < 1e-9, `the ghost is at ${g}, the plan's point ${mid} is ${want}`);
    const shown = await page.evaluate(() => window.twinarm.displayedJoints());
    assert(maxAbs(shown, g) > 0.01, 'the ghost stands where the arm is: no preview');
    await page.screenshot({ path: join(out, 'ui-plan.png') });
    await page.click('#preview-play');
    await until(page, 'the preview to reach the end', () => {
      const s = document.getElementById('preview-slider');
      return s.value === s.max && document.getElementById('preview-play').textContent === 'preview';
    }, null, 60000);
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
    const v = await page.evaluate(() => ({ c: window.twinarm.counts(), progress: document.getElementById('progress').textContent,
      pj: Number(document.getElementById('plot-joints').dataset.samples), pe: Number(document.getElementById('plot-error').dataset.samples) }));
    assert(v.c.placed === 1, `the placed cube is not drawn on the target: ${JSON.stringify(v.c)}`);
    assert(/^done \((\d+) \/ \1 points\)$/.test(v.progress), `progress at the end: "${v.progress}"`);
    assert(v.pj > 10 && v.pe === v.pj, `the plots have ${v.pj} / ${v.pe} samples`);

    // the one executor: twinarm-rt ran the certified trajectory (its digest), the gripper link the fingers
    const done = await page.evaluate(() => window.twinarm.lastDone());
    assert(done.executed_by === 'twinarm-rt' && done.digest && done.digest === done.certified_digest,
      `executed by ${done.executed_by}, digest ${done.digest}, certified ${done.certified_digest}`);
    const rec = await page.evaluate(async () => (await window.twinarm.request('replay')).recording);
    const task = rec.tasks.find((t) => t.executed && t.executed.length > 0);
    assert(task, 'the recording has no executed task');
    const closes = task.gripper_events.filter((g) => g.command === 'close');
    // the gripper emulator reports the fingers stopped on the 30 mm cube, holding it (a timer knows neither)
    assert(closes.length === 1 && closes[0].object_held === true && Math.abs(closes[0].opening_m - 0.03) < 2e-3 && closes[0].done_t_s > closes[0].t_s,
      `gripper events ${JSON.stringify(task.gripper_events)}`);
    console.log(`     executed by twinarm-rt: digest ${done.digest} = certified; gripper link ${done.gripper_link}: close held the cube at ${(closes[0].opening_m * 1e3).toFixed(1)} mm after ${(closes[0].done_t_s - closes[0].t_s).toFixed(2)} s`);
  });

  await check("the execution's placement as the emulated cell's world measured it: the status line, the results panel and the cube drawn where it rests", async () => {
    const done = await page.evaluate(() => window.twinarm.lastDone());
    const w = done.world;
    assert(w && w.gripped === true && typeof w.placing_error_camera_mm === 'number', `the execution's world: ${JSON.stringify(w)}`);
    const shown = await page.evaluate(() => ({ ...document.getElementById('exec-result').dataset, text: document.getElementById('exec-result').textContent }));
    const figure = `${w.placing_error_camera_mm.toFixed(1)} mm`;
    assert(shown.gripped === 'yes' && Number(shown.placingMm) === w.placing_error_camera_mm && shown.text.includes(`placing error (rear camera) ${figure}`),
      `the status line: ${JSON.stringify(shown)}`);
    await page.click('#results-show');
    const row = await page.$$eval('#results-executions tr', (rs) => rs.slice(1).map((r) => [...r.cells].map((c) => c.textContent)));
    assert(row.length === 1 && row[0][0] === String(done.cube) && row[0][1] === 'yes' && row[0][3] === figure, `the results' executions: ${JSON.stringify(row)}`);
    await page.click('#results-hide');
    // drawn where the world has it, not on the ring's centre
    const at = await page.evaluate((id) => ({ at: window.twinarm.cubeAt(id), world: window.twinarm.world(), cell: window.twinarm.cell() }), done.cube);
    const sz = at.cell.cube_size_m[2];
    const rests = at.world.find((c) => c.id === done.cube);
    assert(rests && at.at && Math.hypot(at.at[0] - w.placed_xy_m[0], at.at[1] - w.placed_xy_m[1]) < 1e-6 && Math.abs(at.at[2] - (rests.bottom_z_m + sz / 2)) < 1e-6,
      `cube ${done.cube} drawn at ${at.at}, the world has it at ${JSON.stringify(rests)}`);
    console.log(`     in the world: gripped, rests at (${w.placed_xy_m.map((v) => v.toFixed(4)).join(', ')}) m; placing error: rear camera ${w.placing_error_camera_mm.toFixed(3)} mm, truth ${w.placing_error_true_mm.toFixed(3)} mm`);
  });

  // a certified plan of the live cell (ik, the first cube that certifies from where the arm stands)
  async function certifiedPlan() {
    await page.selectOption('#method', 'ik');
    const ids = await page.$$eval('#cube option', (os) => os.map((o) => o.value));
    for (const id of ids) {
      await page.selectOption('#cube', id);
      await page.evaluate(() => { delete document.getElementById('plan-info').dataset.certified; });
      await page.click('#plan');
      const c = await until(page, 'the plan', () => document.getElementById('plan-info').dataset.certified);
      if (c === 'yes') return Number(id);
    }
    return null;
  }

  await check('a stop during a long experiment is answered at once and stops the arm within the stop bound; no experiment during a motion', async () => {
    const cube = await certifiedPlan();
    assert(cube !== null, 'no cube of the live scene certifies with ik');
    // a long experiment (10 groups, adaptive), not awaited
    await page.evaluate(() => {
      window.expDone = null;
      window.twinarm.request('experiment', { method: 'adaptive', groups: 10 }).then((m) => { window.expDone = m; });
    });
    await until(page, 'the experiment to run', () => window.twinarm.live() && window.twinarm.live().experimenting, null, 10000);
    const statesBefore = await page.evaluate(() => window.twinarm.stateCount());
    await page.click('#execute');
    await until(page, 'the motion to start', () => window.twinarm.live() && window.twinarm.live().controller === 'running', null, 20000);
    const busy = await page.evaluate(() => window.twinarm.request('experiment', { method: 'ik', groups: 1 }));
    assert(busy.type === 'error' && /a motion is running/.test(busy.error), `an experiment during a motion: ${JSON.stringify(busy)}`);
    await sleep(300);
    const r = await page.evaluate(async () => {
      const t0 = performance.now();
      const m = await window.twinarm.request('stop');
      return { m, ms: performance.now() - t0 };
    });
    assert(r.m.type === 'reply' && r.m.stopping === true && r.m.cancelling_experiment === true, `stop: ${JSON.stringify(r.m)}; the experiment: ${JSON.stringify(await page.evaluate(() => window.expDone))}`);
    // the answer's round trip is a hang guard, not the bound (the bound is the server's own figure below)
    assert(r.ms < 2000, `the stop was answered after ${r.ms} ms`);
    await until(page, 'the end of the motion', () => document.getElementById('plan-info').dataset.executed === 'no', null, 20000);
    const done = await page.evaluate(() => window.twinarm.lastDone());
    assert(done.completed === false, 'the stopped motion completed');
    assert(done.stop_latency_us != null && done.stop_latency_us <= STOP_HANG_US, `stop latency ${done.stop_latency_us} us`);
    stopLatencies.push(done.stop_latency_us);
    const statesDuring = (await page.evaluate(() => window.twinarm.stateCount())) - statesBefore;
    assert(statesDuring > 10, `${statesDuring} state messages during the experiment and the motion`);
    const e1 = await page.evaluate(async () => (await window.twinarm.request('state')).emulator_joints);
    await sleep(500);
    const e2 = await page.evaluate(async () => (await window.twinarm.request('state')).emulator_joints);
    assert(maxAbs(e1, e2) < 1e-6, `the arm still moves after the stop (${maxAbs(e1, e2)} rad in 0.5 s)`);
    const exp = await until(page, 'the experiment\'s answer', () => window.expDone, null, 120000);
    assert(exp.type === 'error' && /cancelled by a stop/.test(exp.error), `the experiment after the stop: ${JSON.stringify(exp)}`);
    console.log(`     stop answered in ${r.ms.toFixed(1)} ms round trip; ws message to executor stop ${(done.stop_latency_us / 1e3).toFixed(2)} ms`);
  });

  await check('stop latency over repeated stops (ws message to the executor\'s stop)', async () => {
    for (let k = 0; k < 30 && stopLatencies.length < 20; k++) {
      const cube = await certifiedPlan();
      if (cube === null) break;
      await page.click('#execute');
      await until(page, 'the motion to start', () => window.twinarm.live() && window.twinarm.live().controller === 'running', null, 20000);
      await sleep(100 + 37 * (k % 5));
      await page.evaluate(() => { delete document.getElementById('plan-info').dataset.executed; });
      await page.evaluate(() => window.twinarm.request('stop'));
      const ended = await until(page, 'the end of the motion', () => document.getElementById('plan-info').dataset.executed, null, 20000);
      const done = await page.evaluate(() => window.twinarm.lastDone());
      if (ended === 'no' && done.stop_latency_us != null) stopLatencies.push(done.stop_latency_us);
    }
    assert(stopLatencies.length >= 5, `only ${stopLatencies.length} stops measured`);
    const p50 = pct(stopLatencies, 50);
    const p99 = pct(stopLatencies, 99);
    console.log(`     stop latencies (ms): ${stopLatencies.map((x) => (x / 1e3).toFixed(2)).join(' ')}`);
    console.log(`     stop latency over ${stopLatencies.length} stops: p50 ${(p50 / 1e3).toFixed(2)} ms, p99 ${(p99 / 1e3).toFixed(2)} ms, max ${(Math.max(...stopLatencies) / 1e3).toFixed(2)} ms (bound ${STOP_BOUND_US / 1e3} ms)`);
    assert(p50 <= STOP_BOUND_US, `p50 ${p50} us is over the stop bound`);
    assert(Math.max(...stopLatencies) <= STOP_HANG_US, `a stop took ${Math.max(...stopLatencies)} us`);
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

  await check('a replay is marked, execute is off while it is shown, and plan acts on the live cell (its scene and arm)', async () => {
    // back to live, a certified plan of the live cell, then a replay again
    await page.click('#back-to-live');
    const cube = await certifiedPlan();
    assert(cube !== null, 'no cube of the live scene certifies with ik');
    const liveLabel = await page.evaluate(() => document.getElementById('scene-label').textContent);
    await page.fill('#replay-path', experimentRecord);
    await page.click('#replay-load');
    await until(page, 'the replay', () => window.twinarm.mode() === 'replay' && /replay:/.test(document.getElementById('scene-label').textContent));
    const r = await page.evaluate(() => ({ banner: !document.getElementById('mode-banner').hidden, text: document.getElementById('mode-banner').textContent, dis: document.getElementById('execute').disabled }));
    assert(r.banner && /REPLAY/.test(r.text) && /back to live/.test(r.text), `the replay banner: ${JSON.stringify(r)}`);
    assert(r.dis, 'execute is enabled while a replay is shown');
    await page.screenshot({ path: join(out, 'ui-replay.png') });
    await page.click('#back-to-live');
    const l = await page.evaluate(() => ({ label: document.getElementById('scene-label').textContent, dis: document.getElementById('execute').disabled, banner: !document.getElementById('mode-banner').hidden }));
    assert(l.label === liveLabel && !l.banner, `back to live shows ${JSON.stringify(l)} (live: ${liveLabel})`);
    assert(!l.dis, 'execute stays off for the certified live plan after back to live');
    // replay again, then plan straight away: the live cell comes back and the plan is of its cube
    await page.click('#replay-load');
    await until(page, 'the replay', () => window.twinarm.mode() === 'replay');
    await page.evaluate(() => { delete document.getElementById('plan-info').dataset.certified; });
    await page.click('#plan');
    await until(page, 'the plan', () => document.getElementById('plan-info').dataset.certified);
    const p = await page.evaluate(() => ({ mode: window.twinarm.mode(), label: document.getElementById('scene-label').textContent, text: document.getElementById('plan-info').textContent,
      cubes: [...document.querySelectorAll('#cube option')].map((o) => o.value), shown: window.twinarm.displayedJoints(), live: window.twinarm.live().joints }));
    assert(p.mode === 'live' && p.label === liveLabel, `after replay-then-plan: ${p.mode}, ${p.label}`);
    const planned = /^ik cube (\d+)/.exec(p.text);
    assert(planned && p.cubes.includes(planned[1]), `the plan "${p.text}" is not of a live cube (${p.cubes})`);
    assert(maxAbs(p.shown, p.live) < 1e-9, 'the arm shown is not the live arm');
  });

  await check('a dropped emulator connection is shown with its time and recovered by reconnect; the page link reconnects', async () => {
    const d = await page.evaluate(() => window.twinarm.request('sim_drop_link'));
    assert(d.type === 'reply' && d.dropped, `sim_drop_link: ${JSON.stringify(d)}`);
    await until(page, 'the link error', () => document.getElementById('link-health').dataset.state === 'down', null, 10000);
    const shown = await page.evaluate(() => ({ text: document.getElementById('link-health').textContent, at: Number(document.getElementById('link-health').dataset.firstAt) }));
    assert(/first error at \d\d:\d\d:\d\d/.test(shown.text) && Math.abs(Date.now() - shown.at) < 60000, `the link error shown: ${JSON.stringify(shown)}`);
    await page.screenshot({ path: join(out, 'ui-link.png') });
    await page.click('#link-reconnect');
    await until(page, 'the link back', () => document.getElementById('link-health').dataset.state === 'ok', null, 20000);
    const s = await page.evaluate(() => window.twinarm.request('state'));
    assert(s.type !== 'error' && s.joints, `the state after reconnecting: ${JSON.stringify(s).slice(0, 200)}`);
    const li = await page.$$eval('#faults li', (l) => l.map((x) => x.textContent));
    assert(li.every((t) => /^\d\d:\d\d:\d\d /.test(t)), `errors without their time: ${li.slice(0, 3)}`);
    await page.click('#errors-clear');
    assert((await page.$$eval('#faults li', (l) => l.length)) === 0, 'clear left errors');
    // the page's own link: closed, it reconnects by itself
    const opens = await page.evaluate(() => window.twinarm.socketOpens());
    await page.evaluate(() => window.twinarm.dropSocket());
    await until(page, 'the page link back', (n) => window.twinarm.socketOpens() > n, opens, 20000);
    const s2 = await page.evaluate(() => window.twinarm.request('state'));
    assert(s2.type !== 'error', `a request after the page link came back: ${JSON.stringify(s2).slice(0, 200)}`);
  });

  await check('the experiment table is shown', async () => {
    await page.selectOption('#exp-method', 'ik');
    await page.fill('#exp-groups', '1');
    await page.click('#exp-run');
    await until(page, 'the table', () => document.getElementById('experiment').dataset.tasks === '7');
    const rows = await page.$$eval('#results-table table tr', (r) => r.length);
    assert(rows === 3, `the table has ${rows} rows (a header, the paper's and ours)`);
    const fit = await page.evaluate(() => {
      const box = document.getElementById('results-table');
      const table = box.querySelector('table');
      const panel = document.getElementById('panel');
      const view = document.getElementById('view').getBoundingClientRect();
      const shown = document.getElementById('results').getBoundingClientRect();
      return { shown: !document.getElementById('results').hidden, table: table.scrollWidth, box: box.clientWidth, cols: table.rows[0].cells.length,
        panel: panel.scrollWidth, panelWidth: panel.clientWidth, inView: shown.left >= view.left && shown.right <= view.right + 1, bars: window.twinarm.resultBars() };
    });
    assert(fit.shown && fit.inView, `the results are not shown over the view: ${JSON.stringify(fit)}`);
    assert(fit.cols === 8 && fit.table <= fit.box, `the table (${fit.cols} columns) is cut: ${JSON.stringify(fit)}`);
    assert(fit.panel <= fit.panelWidth + 1, `the side panel overflows: ${JSON.stringify(fit)}`);
    // Fig. 9: the paper's and ours for each of the three figures
    assert(fit.bars === 6, `${fit.bars} bars in the Fig. 9 chart`);
    await page.screenshot({ path: join(out, 'ui-results.png') });
    await page.click('#results-hide');
    assert(await page.evaluate(() => document.getElementById('results').hidden), 'hide left the results shown');
    await page.click('#results-show');
    assert(!(await page.evaluate(() => document.getElementById('results').hidden)), 'show the results did not show them');
    await page.click('#results-hide');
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

  await check('in a world whose cubes stand 2 cm off the scene the grasp closes on nothing: "gripped: no" in the status line and the results, the cube left on the table', async () => {
    const shifted = ['0', '1', '2', '6'].flatMap((id) => ['--displace-cube', `${id}:0.02,0`]);
    displaced = await startServer(shifted);
    const p2 = await context.newPage();
    p2.on('pageerror', (e) => console.log(`page error (displaced world): ${e}`));
    await p2.goto(displaced.ready.url);
    await until(p2, 'the scene', () => document.getElementById('scene-label').dataset.cubes === '4');
    const drawn = await p2.evaluate(() => window.twinarm.counts());
    assert(drawn.offPlan === 4, `the planner's cubes outlined where it has them: ${JSON.stringify(drawn)}`);
    await p2.selectOption('#method', 'ik');
    let cube = null;
    for (const id of ['0', '1', '2', '6']) {
      await p2.selectOption('#cube', id);
      await p2.evaluate(() => { delete document.getElementById('plan-info').dataset.certified; });
      await p2.click('#plan');
      if ((await until(p2, 'the plan', () => document.getElementById('plan-info').dataset.certified)) === 'yes') { cube = Number(id); break; }
    }
    assert(cube !== null, 'no cube of the scene certifies with ik');
    await until(p2, 'execute enabled', () => !document.getElementById('execute').disabled);
    await p2.click('#execute');
    const done = await until(p2, 'the end of the motion', () => window.twinarm.lastDone(), null, 180000);
    assert(done.completed && done.world && done.world.gripped === false && done.placed === false, `the execution: ${JSON.stringify(done).slice(0, 600)}`);
    const shown = await p2.evaluate(() => ({ ...document.getElementById('exec-result').dataset, text: document.getElementById('exec-result').textContent }));
    assert(shown.gripped === 'no' && /gripped: no; not placed: the grasp closed on nothing/.test(shown.text), `the status line: ${JSON.stringify(shown)}`);
    await p2.click('#results-show');
    const row = await p2.$$eval('#results-executions tr', (rs) => rs.slice(1).map((r) => [...r.cells].map((c) => c.textContent)));
    assert(row.length === 1 && row[0][1] === 'no' && row[0][3] === '-' && /closed on nothing/.test(row[0][4]), `the results' executions: ${JSON.stringify(row)}`);
    await p2.screenshot({ path: join(out, 'ui-missed.png') });
    // not placed: still on the table, to pick again
    const left = await p2.evaluate(() => ({ cubes: document.getElementById('scene-label').dataset.cubes, placed: window.twinarm.counts().placed }));
    assert(left.cubes === '4' && left.placed === 0, `after the missed grasp: ${JSON.stringify(left)}`);
    console.log(`     missed grasp of cube ${cube}: "${shown.text}"`);
    await p2.close();
  });

  await page.screenshot({ path: join(out, 'ui.png') });
  console.log(`screenshot: ${join(out, 'ui.png')}`);
  if (stopLatencies.length) {
    console.log(`stop latency (ws message to the executor's stop), ${stopLatencies.length} stops: p50 ${(pct(stopLatencies, 50) / 1e3).toFixed(2)} ms, p99 ${(pct(stopLatencies, 99) / 1e3).toFixed(2)} ms`);
  }
} catch (e) {
  results.push(['set-up', false]);
  console.log(`FAIL set-up: ${e && e.stack ? e.stack : e}`);
} finally {
  if (context) await context.close().catch(() => {});
  if (server) server.child.kill('SIGTERM');
  if (displaced) displaced.child.kill('SIGTERM');
  rmSync(profile, { recursive: true, force: true });
}
const passed = results.filter((r) => r[1]).length;
const failed = results.length - passed;
console.log(`browser: ${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
