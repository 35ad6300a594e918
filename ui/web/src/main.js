// The page: one WebSocket to `twinarm ui`, the cell in 3D, the panels.
import { CellView } from './scene3d.js';
import { forward, tcpPosition } from './kinematics.js';
import { ExecutionPlots } from './plots.js';
import { drawFig9, executionOutcome, executionsHtml, tableHtml } from './results.js';

const $ = (id) => document.getElementById(id);
const view = new CellView($('view'));
if (!view.webgl) $('webgl-note').textContent = 'WebGL is not available in this browser: the 3D view is off (the panels work).';

const state = {
  info: null,
  scene: null,
  selectedCube: null,
  task: null, // the last planned task (recorded form)
  executable: false,
  executing: false,
  live: null,
  mode: 'live', // or 'replay'
  world: null, // the emulated cell's standing cubes (null: no world)
  executions: [], // this page's execution_done messages
  replay: null, // { recording, task, frames, index, playing, ended }
  errors: [],
  nextId: 1,
  pending: new Map(),
  liveScene: null, // the live cell's last scene message (a replay does not replace it)
  progress: '-',
  preview: null, // { frames, index, playing }
  socket: { ws: null, retryMs: 500, timer: null, opens: 0, firstError: null },
};
const plots = new ExecutionPlots($('plot-joints'), $('plot-error'));
plots.draw();
const clock = (ms = Date.now()) => new Date(ms).toLocaleTimeString([], { hour12: false });

// ---- WebSocket: the page's token from /token, then /ws; retried with backoff ----
async function connect() {
  const sk = state.socket;
  clearTimeout(sk.timer);
  sk.timer = null;
  $('ws-state').textContent = 'connecting…';
  let token;
  try {
    const r = await fetch('/token', { cache: 'no-store' });
    if (!r.ok) throw new Error(`/token answered ${r.status}`);
    token = (await r.json()).token;
  } catch (e) {
    socketLost(`cannot get the page's token: ${e.message || e}`);
    return;
  }
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws?token=${encodeURIComponent(token)}`);
  sk.ws = ws;
  ws.onopen = () => {
    sk.opens++;
    sk.retryMs = 500;
    $('ws-state').textContent = `page link: connected at ${clock()}`;
    $('ws-state').className = 'ok';
    $('ws-state').dataset.state = 'open';
  };
  ws.onclose = () => {
    if (sk.ws !== ws) return;
    // requests in flight get no answer on this socket: answer them here
    for (const [id, { resolve }] of state.pending) resolve({ id, type: 'error', error: 'the page link closed before the answer' });
    state.pending.clear();
    socketLost('the page link closed');
  };
  ws.onmessage = (ev) => {
    let m;
    try { m = JSON.parse(ev.data); } catch (e) { showError(`bad message from the server: ${e}`); return; }
    if (m.id != null && state.pending.has(m.id)) {
      const { resolve } = state.pending.get(m.id);
      state.pending.delete(m.id);
      resolve(m);
    } else if (m.type === 'error') {
      showError(m.error);
    }
    onPush(m);
  };
}

function socketLost(why) {
  const sk = state.socket;
  if (!sk.firstError) sk.firstError = { t: Date.now(), why };
  const wait = sk.retryMs;
  sk.retryMs = Math.min(sk.retryMs * 2, 8000);
  $('ws-state').textContent = `page link: ${why} (first error ${clock(sk.firstError.t)}: ${sk.firstError.why}); retrying in ${(wait / 1000).toFixed(1)} s`;
  $('ws-state').className = 'error';
  $('ws-state').dataset.state = 'down';
  clearTimeout(sk.timer);
  sk.timer = setTimeout(connect, wait);
}

function request(type, fields = {}) {
  const id = state.nextId++;
  const ws = state.socket.ws;
  if (!ws || ws.readyState !== WebSocket.OPEN) {
    const m = { id, type: 'error', error: 'the page link is down (reconnecting)' };
    showError(`${type}: ${m.error}`);
    return Promise.resolve(m);
  }
  return new Promise((resolve) => {
    state.pending.set(id, { resolve });
    ws.send(JSON.stringify({ id, type, ...fields }));
  }).then((m) => {
    if (m.type === 'error') showError(`${type}: ${m.error}`);
    return m;
  });
}

function sendRaw(text) { // for the tests: exactly these bytes
  state.socket.ws.send(text);
}

function showError(text) {
  state.errors.push(text);
  const li = document.createElement('li');
  li.textContent = `${clock()} ${text}`;
  li.dataset.text = text;
  $('faults').prepend(li);
}

// a success: the errors shown so far are old (grey, kept until cleared)
function markErrorsOld() {
  for (const li of $('faults').children) li.className = 'old';
}

$('errors-clear').onclick = () => {
  $('faults').innerHTML = '';
  request('clear_errors');
};
$('link-reconnect').onclick = async () => {
  const sk = state.socket;
  if (!sk.ws || sk.ws.readyState !== WebSocket.OPEN) {
    sk.retryMs = 500;
    connect();
    return;
  }
  const r = await request('reconnect');
  if (r.type === 'reply') {
    markErrorsOld();
    onState({ ...r, type: 'state' });
  }
};
connect();
for (const b of document.querySelectorAll('#view-presets button')) b.onclick = () => view.preset(b.dataset.view);
$('show-boxes').checked = false;
$('show-boxes').onchange = () => view.showBoxes($('show-boxes').checked);

// ---- the robot as it looks: each link's convex hull, from the server once ----
const hulls = fetch('/api/robot/hulls').then(async (r) => {
  if (!r.ok) throw new Error(`/api/robot/hulls answered ${r.status}: ${(await r.text()).trim()}`);
  const h = await r.json();
  if (!h || !Array.isArray(h.links) || h.links.length !== 7) throw new Error('/api/robot/hulls: not the 7 links Link_0 .. Link_6');
  return h;
});
hulls.then((h) => {
  state.hullsSource = h.source;
  view.setHulls(h);
  view.buildGhost();
}, (e) => {
  // the links as the twin checks them, so the arm is still seen
  showError(`the robot's link hulls: ${e.message || e}; the links are drawn as their collision boxes`);
  $('show-boxes').checked = true;
  view.showBoxes(true);
});

// ---- pushes ----------------------------------------------------------------
function onPush(m) {
  switch (m.type) {
    case 'info':
      state.info = m;
      $('link').textContent = `robot: ${m.link}; gripper: ${m.gripper}`;
      $('link').className = '';
      view.setCell(m.cell, m.cameras);
      view.setRobot(m.robot, m.cell); // with the hulls once they are here (setHulls)
      view.buildGhost();
      for (const [k, why] of Object.entries(m.methods)) {
        const o = [...$('method').options].find((x) => x.value === k);
        if (o && why) o.textContent = `${k} (not available)`;
      }
      break;
    case 'scene':
      state.liveScene = m;
      if (state.mode === 'live') setScene(m.scene, m.label, m.placed, m.world_cubes);
      break;
    case 'state':
      onState(m);
      break;
    case 'execution_done':
      state.executing = false;
      state.executable = false;
      $('execute').disabled = true;
      $('plan-info').textContent = m.completed
        ? `executed: ${m.steps} servo steps, ${m.duration_s.toFixed(2)} s; max following error ${(m.max_following_error_rad * 1e3).toFixed(2)} mrad; end error ${m.end_error_rad == null ? '-' : (m.end_error_rad * 1e3).toFixed(3) + ' mrad'}`
        : 'execution ended without completing';
      $('plan-info').dataset.executed = m.completed ? 'yes' : 'no';
      state.progress = m.completed ? `done (${state.live && state.live.points_total ? `${state.live.points_total} / ${state.live.points_total} points` : 'all points'})` : 'stopped';
      $('progress').textContent = state.progress;
      $('progress').dataset.done = m.completed ? 'yes' : 'no';
      state.lastDone = m;
      if (m.stop_latency_us != null) $('plan-info').textContent += `; stopped ${(m.stop_latency_us / 1e3).toFixed(2)} ms after the stop arrived`;
      if (m.completed) markErrorsOld();
      for (const f of m.faults) showError(`execution: ${f}`);
      showExecution(m);
      break;
    case 'fault':
      showError(m.fault);
      break;
    case 'experiment':
      showExperiment(m.experiment);
      break;
    default:
      break;
  }
}

// the scene of the planner, the cubes this session placed and (in the
// emulated cell) the world's standing cubes, which are what is drawn
function setScene(scene, label, placed = [], world = null) {
  state.scene = scene;
  state.world = world || null;
  $('scene-label').textContent = `${label}: ${scene.cubes.length} cubes, ${scene.obstacles.length} obstacles`;
  $('scene-label').dataset.cubes = scene.cubes.length;
  $('scene-label').dataset.obstacles = scene.obstacles.length;
  const sel = $('cube');
  const keep = state.selectedCube;
  sel.innerHTML = '';
  for (const c of scene.cubes) {
    const o = document.createElement('option');
    o.value = c.id;
    o.textContent = `cube ${c.id} (${c.xy_m[0].toFixed(3)}, ${c.xy_m[1].toFixed(3)})`;
    sel.appendChild(o);
  }
  if (scene.cubes.some((c) => c.id === keep)) sel.value = keep;
  state.selectedCube = scene.cubes.length ? Number(sel.value) : null;
  view.setScene(scene, state.selectedCube, placed || [], state.world);
  state.placed = placed || [];
}

// ---- live and replay ----------------------------------------------------------
function enterReplay(what) {
  state.mode = 'replay';
  stopPreview();
  view.ghostPose(null); // the ghost previews the live plan: not over a replay
  $('mode-banner').hidden = false;
  $('mode-text').textContent = `REPLAY: ${what}. The live cell is not shown; plan, load and execute act on the live cell.`;
  $('mode-banner').dataset.mode = 'replay';
  $('execute').disabled = true;
}

// shows the live cell again: its scene, the arm where it is, the last plan
function backToLive() {
  if (state.replay) state.replay.playing = false;
  $('replay-play').textContent = 'play';
  state.mode = 'live';
  $('mode-banner').hidden = true;
  $('mode-banner').dataset.mode = 'live';
  if (state.liveScene) setScene(state.liveScene.scene, state.liveScene.label, state.liveScene.placed, state.liveScene.world_cubes);
  if (state.live && state.live.joints) { view.joints = null; view.pose(state.live.joints); }
  view.drawTask(state.task);
  $('execute').disabled = !state.executable || state.executing;
}
$('back-to-live').onclick = backToLive;
const live = () => { if (state.mode !== 'live') backToLive(); };

// Follows a cube through a motion: it rides with the TCP while held and
// stays where it was let go. `step(q, heldId)` returns its world matrix.
class CubeTracker {
  constructor(id) {
    this.id = id;
    this.last = view.cubeHome(id);
    this.offset = null;
  }

  step(q, held) {
    if (!this.last || !state.info) return null;
    if (held) {
      const tcp = forward(state.info.robot, q).tcp;
      if (!this.offset) this.offset = tcp.clone().invert().multiply(this.last);
      this.last = tcp.multiply(this.offset);
    } else {
      this.offset = null;
    }
    return this.last.clone();
  }
}

const fmt = (v, d = 4) => (v == null ? '-' : Number(v).toFixed(d));

function onState(m) {
  state.live = m;
  state.stateCount = (state.stateCount || 0) + 1;
  if (m.executing !== undefined) state.executing = m.executing;
  if (m.executing && m.t_s != null) plots.add(m);
  if (m.points_total) {
    state.progress = `${m.points_done} / ${m.points_total} points, segment ${m.segment}`;
    $('progress').textContent = state.progress;
    $('progress').dataset.done = 'no';
  }
  showLinkHealth(m);
  if (m.joints && state.mode === 'live') {
    view.pose(m.joints);
    if (m.opening_m != null) view.setOpening(m.opening_m);
    if (m.executing && m.gripper && state.task) {
      if (!state.tracker || state.tracker.id !== state.task.cube) state.tracker = new CubeTracker(state.task.cube);
      // held once the fingers stopped on it (a close on nothing shuts them)
      const cubeM = state.info ? state.info.cell.cube_size_m[0] : 0;
      const held = m.gripper === 'close' && (m.opening_m == null || m.opening_m > 0.5 * cubeM);
      const cm = state.tracker.step(m.joints, held);
      if (cm) view.setCubeMatrix(state.task.cube, cm);
    }
  }
  const rows = [
    ['link', m.link_error ? `error: ${m.link_error}` : 'ok'],
    ['moving', m.executing ? 'yes' : 'no'],
    ['controller', m.controller || 'idle'],
    ['joints (deg)', m.joints ? m.joints.map((q) => (q * 180 / Math.PI).toFixed(2)).join(' ') : '-'],
    ['TCP (m)', m.tcp_m ? m.tcp_m.map((v) => fmt(v, 3)).join(' ') : '-'],
    ['gripper', m.gripper ? `${m.gripper} (${fmt((m.opening_m || 0) * 1e3, 1)} mm)` : '-'],
  ];
  const html = rows.map(([k, v]) => `<tr><td>${k}</td><td>${v}</td></tr>`).join('');
  if (html !== state.stateHtml) { $('robot-state').innerHTML = html; state.stateHtml = html; }
}

// the robot link: ok, or down since its first error (with the time); kept until cleared
function showLinkHealth(m) {
  const el = $('link-health');
  const first = m.link_first_error;
  if (m.link_error) {
    el.textContent = `robot link down: ${m.link_error}; first error at ${first ? clock(first.unix_ms) : clock()}: ${first ? first.error : m.link_error} (retrying with backoff; or reconnect)`;
    el.className = 'error';
    el.dataset.state = 'down';
    el.dataset.firstAt = first ? first.unix_ms : '';
  } else if (m.joints) {
    el.textContent = first ? `robot link ok (restored; first error at ${clock(first.unix_ms)}: ${first.error})` : 'robot link ok';
    el.className = first ? 'muted' : 'ok';
    el.dataset.state = 'ok';
  }
}

// ---- scene, plan, execute --------------------------------------------------
$('scene-load').onclick = async () => {
  live();
  const src = $('scene-source').value;
  const arg = $('scene-arg').value.trim();
  const f = src === 'file' ? { source: 'file', path: arg } : { source: src, group: Number(arg) };
  const r = await request('get_scene', f);
  if (r.type === 'reply') { setScene(r.scene, r.label, [], r.world_cubes); clearPlan(); markErrorsOld(); }
};
$('cube').onchange = () => {
  state.selectedCube = Number($('cube').value);
  if (state.scene) view.setScene(state.scene, state.selectedCube, state.placed || [], state.mode === 'live' ? state.world : null);
};

function clearPlan() {
  state.task = null;
  state.executable = false;
  state.tracker = null;
  $('execute').disabled = true;
  $('plan-info').textContent = 'no plan';
  view.drawTask(null);
  setPreview(null);
}

$('plan').onclick = async () => {
  live();
  const r = await request('plan', { cube: Number($('cube').value), method: $('method').value });
  if (r.type !== 'reply') return;
  if (state.mode !== 'live') backToLive();
  markErrorsOld();
  state.task = r.task;
  state.tracker = null;
  state.executable = r.executable;
  $('execute').disabled = !r.executable;
  view.drawTask(r.task);
  $('plan-info').innerHTML = describeTask(r.task);
  $('plan-info').dataset.result = r.task.screening.result;
  $('plan-info').dataset.certified = r.certified ? 'yes' : 'no';
  setPreview(r.task);
};

// ---- the ghost arm: the planned motion before it is executed -------------------
function stopPreview() {
  if (state.preview) state.preview.playing = false;
  $('preview-play').textContent = 'preview';
}

function setPreview(task) {
  stopPreview();
  const pts = task && task.trajectory ? task.trajectory : [];
  state.preview = pts.length ? { frames: pts.map((p) => p.joints), index: 0, playing: false } : null;
  $('preview-slider').max = Math.max(0, pts.length - 1);
  $('preview-slider').value = 0;
  $('preview-slider').disabled = !pts.length;
  $('preview-play').disabled = !pts.length;
  view.ghostPose(null);
  $('preview-info').textContent = pts.length ? `ghost: ${pts.length} points (scrub or preview)` : '';
}

function showPreview(k) {
  const pv = state.preview;
  if (!pv) return;
  pv.index = Math.max(0, Math.min(k, pv.frames.length - 1));
  view.ghostPose(pv.frames[pv.index]);
  $('preview-slider').value = pv.index;
  $('preview-info').textContent = `ghost: point ${pv.index + 1} / ${pv.frames.length}`;
  $('preview-info').dataset.index = pv.index;
}
$('preview-slider').oninput = () => showPreview(Number($('preview-slider').value));
$('preview-play').onclick = () => {
  const pv = state.preview;
  if (!pv) return;
  if (pv.playing) { stopPreview(); return; }
  pv.playing = true;
  $('preview-play').textContent = 'pause';
  if (pv.index >= pv.frames.length - 1) pv.index = 0;
  let last = performance.now();
  const tick = (now) => {
    if (!pv.playing || state.preview !== pv) return;
    // 60 points a second
    const k = pv.index + Math.max(1, Math.round((now - last) / 16.7));
    last = now;
    showPreview(k);
    if (pv.index >= pv.frames.length - 1) { stopPreview(); return; }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
};

function describeTask(t) {
  const s = t.screening;
  const segs = t.plan ? t.plan.segments : [];
  const policy = segs.filter((g) => g.made_by === 'policy').length;
  let head;
  if (s.result === 'certified') head = `<span class="ok">certified</span>, least clearance ${fmt(s.min_clearance_m * 1e3, 1)} mm, placing error ${fmt(s.placing_error_mm, 2)} mm`;
  else if (s.result === 'collision') head = `<span class="error">collides</span>: ${s.pair.join(' / ')} in ${s.phase} (never executed)`;
  else head = `<span class="error">not planned</span>: ${s.reason}`;
  const ik = t.ik_collision ? `; the IK path hit ${t.ik_collision.pair.join(' / ')} (marked)` : '';
  return `${t.method} cube ${t.cube}: ${head}. ${segs.length} segments (${policy} by the policy), ${t.trajectory.length} points, plan ${fmt(t.metrics.plan_time_us / 1e3, 2)} ms${ik}`;
}

$('execute').onclick = async () => {
  if (state.mode !== 'live') return; // disabled while a replay is shown
  stopPreview();
  view.ghostPose(null);
  plots.reset();
  const r = await request('execute');
  if (r.type === 'reply') {
    state.executing = true;
    state.progress = 'starting';
    $('progress').textContent = state.progress;
    $('progress').dataset.done = 'no';
    $('execute').disabled = true;
    $('plan-info').dataset.executed = 'running';
  }
};
$('stop').onclick = () => request('stop');

// ---- replay ----------------------------------------------------------------
$('replay-load').onclick = async () => {
  const path = $('replay-path').value.trim();
  const r = await request('replay', path ? { path } : {});
  if (r.type !== 'reply') return;
  const rec = r.recording;
  state.replay = { recording: rec, frames: [], index: 0, playing: false, ended: false };
  const sel = $('replay-task');
  sel.innerHTML = '';
  const result = { certified: 'certified', collision: 'collides', not_planned: 'not planned' };
  rec.tasks.forEach((t, i) => {
    if (!t.trajectory.length && !t.executed.length) return;
    const o = document.createElement('option');
    o.value = i;
    o.dataset.result = t.screening.result;
    o.dataset.executed = t.executed.length ? 'yes' : 'no';
    o.textContent = `task ${i}: ${t.method} cube ${t.cube}${t.group != null ? ` (group ${t.group})` : ''}, ${result[t.screening.result] || t.screening.result}${t.executed.length ? ', executed' : ''}`;
    sel.appendChild(o);
  });
  if (!sel.options.length) {
    $('replay-info').textContent = 'the recording has no task with a path to replay';
    return;
  }
  // an experiment's recording: its summary (one method's, or a list with --method all)
  if (rec.summary) showExperiment({ summary: rec.summary, table: null });
  selectReplayTask(Number(sel.value));
};
$('replay-task').onchange = () => selectReplayTask(Number($('replay-task').value));

function selectReplayTask(i) {
  const rp = state.replay;
  const t = rp.recording.tasks[i];
  const scene = rp.recording.scenes[t.scene];
  // executed steps when there are any (measured joints), else the planned path, 10 frames a segment
  let frames = [];
  let source;
  if (t.executed.length) {
    // held from a close command to the next open command
    const ev = t.gripper_events;
    const heldAt = (ts) => {
      let h = false;
      for (const e of ev) if (e.t_s <= ts) h = e.command === 'close';
      return h;
    };
    frames = t.executed.map((e) => ({ q: e.measured, t: e.t_s, held: heldAt(e.t_s) }));
    source = 'executed';
  } else {
    const pts = t.trajectory;
    for (let k = 0; k + 1 < pts.length; k++) {
      for (let s = 0; s < 10; s++) {
        const u = s / 10;
        frames.push({ q: pts[k].joints.map((a, j) => a + (pts[k + 1].joints[j] - a) * u), t: (k * 10 + s) * 0.02, opening: pts[k + 1].opening_m, held: pts[k].held_cube === t.cube && pts[k + 1].held_cube === t.cube });
      }
    }
    if (pts.length) frames.push({ q: pts[pts.length - 1].joints, t: pts.length * 0.2, opening: pts[pts.length - 1].opening_m, held: false });
    source = 'planned';
  }
  Object.assign(rp, { task: i, frames, index: 0, playing: false, ended: false, source });
  const group = t.group != null ? `, group ${t.group}` : '';
  enterReplay(`${rp.recording.source} recording, task ${i}${group}`);
  setScene(scene.scene, `replay: ${rp.recording.source} recording, scene ${t.scene}${group}`);
  view.drawTask(t);
  // the cube's pose in every frame, computed once (the slider can jump anywhere)
  const tracker = new CubeTracker(t.cube);
  for (const f of frames) f.cube = tracker.step(f.q, f.held);
  rp.cube = t.cube;
  $('replay-slider').max = Math.max(0, frames.length - 1);
  $('replay-slider').value = 0;
  $('replay-slider').disabled = frames.length === 0;
  $('replay-play').disabled = frames.length === 0;
  showFrame(0);
}

function showFrame(k) {
  const rp = state.replay;
  if (!rp || !rp.frames.length) return;
  rp.index = Math.max(0, Math.min(k, rp.frames.length - 1));
  const f = rp.frames[rp.index];
  view.pose(f.q);
  if (f.opening != null) view.setOpening(f.opening);
  if (f.cube) view.setCubeMatrix(rp.cube, f.cube);
  $('replay-slider').value = rp.index;
  rp.ended = rp.index === rp.frames.length - 1;
  $('replay-info').textContent = `${rp.source} path, frame ${rp.index + 1} / ${rp.frames.length}, t = ${f.t.toFixed(2)} s${rp.ended ? ' (end)' : ''}`;
  $('replay-info').dataset.ended = rp.ended ? 'yes' : 'no';
}

$('replay-slider').oninput = () => {
  if (state.mode !== 'replay') selectReplayTask(state.replay.task);
  showFrame(Number($('replay-slider').value));
};
$('replay-play').onclick = () => {
  const rp = state.replay;
  if (!rp) return;
  if (state.mode !== 'replay') selectReplayTask(rp.task);
  if (rp.ended) showFrame(0);
  rp.playing = !rp.playing;
  $('replay-play').textContent = rp.playing ? 'pause' : 'play';
  let last = performance.now();
  const t0 = rp.frames[rp.index].t;
  let clock = t0;
  const tick = (now) => {
    if (!rp.playing || state.replay !== rp) return;
    clock += (now - last) / 1000;
    last = now;
    let k = rp.index;
    while (k + 1 < rp.frames.length && rp.frames[k + 1].t <= clock) k++;
    showFrame(k);
    if (rp.ended) {
      rp.playing = false;
      $('replay-play').textContent = 'play';
      return;
    }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
};

// ---- experiment ------------------------------------------------------------
$('exp-run').onclick = async () => {
  $('experiment').textContent = 'running…';
  $('experiment').dataset.tasks = ''; // the table shown is this run's, not an earlier one's
  const r = await request('experiment', { method: $('exp-method').value, groups: Number($('exp-groups').value) });
  if (r.type === 'reply') { showExperiment(r, true); markErrorsOld(); } else $('experiment').textContent = `not run: ${r.error}`;
};

// the summary lines in the side panel; the table and the Fig. 9 bars over the
// view (`open`: shown at once, else behind "show the results")
function showExperiment(e, open = false) {
  const all = Array.isArray(e.summary) ? e.summary : (e.summary ? [e.summary] : []);
  let html = '';
  for (const s of all) html += `<div>${s.method}: ${s.tasks} tasks, collision avoidance ${fmt(s.collision_avoidance_pct, 0)} %, first-attempt success ${fmt(s.first_attempt_success_pct, 0)} %</div>`;
  if (e.recording) {
    // the run's recording, ready to replay
    html += `<div>recording: ${e.recording}</div>`;
    $('replay-path').value = e.recording;
  }
  $('experiment').innerHTML = html;
  $('experiment').dataset.tasks = all.length ? all[0].tasks : '';
  $('experiment').dataset.recording = e.recording || '';
  $('results-table').innerHTML = e.table ? tableHtml(e.table) : '';
  $('results-what').textContent = e.groups != null ? `${e.method}, ${e.groups} group${e.groups === 1 ? '' : 's'}` : (e.table ? '' : 'the recording\'s summary');
  const methods = (state.info && state.info.fig9) || {};
  state.resultBars = all.length ? drawFig9($('results-chart'), all, methods) : 0;
  $('results-chart').hidden = !all.length;
  $('results-show').hidden = !all.length && !e.table && !state.executions.length;
  if (open) $('results').hidden = false;
}

// an execution's outcome: the status line under the plan and the session's
// executions in the results (in the emulated cell: whether the fingers
// gripped the cube and the rear camera's placing error)
function showExecution(m) {
  const o = executionOutcome(m);
  const el = $('exec-result');
  el.hidden = false;
  el.textContent = `cube ${m.cube}: ${o.text}`;
  el.dataset.gripped = o.gripped == null ? '' : (o.gripped ? 'yes' : 'no');
  el.dataset.placingMm = o.placingMm == null ? '' : String(o.placingMm);
  el.className = o.gripped === false ? 'error' : 'muted';
  state.executions.push(m);
  $('results-executions').innerHTML = executionsHtml(state.executions);
  // no experiment's bars yet: no empty chart above the executions
  if (!state.resultBars) $('results-chart').hidden = true;
  $('results-show').hidden = false;
}
$('results-hide').onclick = () => { $('results').hidden = true; };
$('results-show').onclick = () => { $('results').hidden = false; };

// ---- what the tests read -----------------------------------------------------
window.twinarm = {
  displayedJoints: () => (view.joints ? view.joints.slice() : null),
  displayedTcp: () => (view.joints && state.info ? tcpPosition(state.info.robot, view.joints) : null),
  live: () => state.live,
  counts: () => ({ ...view.counts }),
  errors: () => state.errors.slice(),
  replay: () => (state.replay ? { index: state.replay.index, frames: state.replay.frames.length, ended: state.replay.ended, source: state.replay.source } : null),
  executing: () => state.executing,
  mode: () => state.mode,
  lastTask: () => state.task,
  lastDone: () => state.lastDone,
  stateCount: () => state.stateCount || 0,
  renders: () => view.renders,
  frames: () => view.frames,
  ghost: () => (view.ghost && view.ghost.visible && view.ghostJoints ? view.ghostJoints.slice() : null),
  socketOpens: () => state.socket.opens,
  dropSocket: () => state.socket.ws && state.socket.ws.close(),
  view: (name) => view.preset(name),
  robotMeshes: () => view.robotMeshes(),
  hullsSource: () => state.hullsSource || null,
  resultBars: () => state.resultBars || 0,
  cubeAt: (id) => view.cubeAt(id),
  cell: () => (state.info ? state.info.cell : null),
  world: () => state.world,
  webgl: view.webgl,
  sendRaw,
  request,
};
