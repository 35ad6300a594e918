// The results over the 3D view: the experiment's table at full width
// (8 columns do not fit the side panel) and the report's Fig. 9 bars, the
// paper's physical cell (grey) beside twinarm on the twin (blue); and this
// page's executions as the emulated cell's world saw them (gripped or not,
// where the cube came to rest, the rear camera's placing error).

const METRICS = [
  ['collision avoidance', '%', 'collision_avoidance_pct'],
  ['first-attempt success', '%', 'first_attempt_success_pct'],
  ['placing accuracy (mean)', 'mm', 'placing_mean_mm'],
];
const PAPER = '#969696';
const OURS = '#1f6fd1';

// the Markdown table of the server as an HTML table
export function tableHtml(markdown) {
  const lines = markdown.trim().split('\n').filter((l) => l.startsWith('|') && !/^\|[-| ]+\|$/.test(l));
  const esc = (t) => t.replace(/&/g, '&amp;').replace(/</g, '&lt;');
  return '<table class="md">' + lines.map((l, i) => {
    const cells = l.split('|').slice(1, -1).map((c) => esc(c.trim()));
    const tag = i === 0 ? 'th' : 'td';
    return `<tr>${cells.map((c) => `<${tag}>${c}</${tag}>`).join('')}</tr>`;
  }).join('') + '</table>';
}

// Fig. 9 on `canvas`: one panel per metric, per method the paper's bar (when
// the paper has the method) and ours. `summaries`: the experiment's
// summaries; `methods`: the info message's `fig9` (name and paper figures by method).
export function drawFig9(canvas, summaries, methods) {
  const g = canvas.getContext('2d');
  if (!g) return 0;
  const W = canvas.width;
  const H = canvas.height;
  g.clearRect(0, 0, W, H);
  g.fillStyle = '#fff';
  g.fillRect(0, 0, W, H);
  g.font = '12px system-ui, sans-serif';
  let bars = 0;
  const pw = W / METRICS.length;
  METRICS.forEach(([title, unit, key], k) => {
    const x0 = k * pw + 34;
    const x1 = (k + 1) * pw - 8;
    const y0 = 22;
    const y1 = H - 34;
    const rows = summaries.map((s) => {
      const m = methods[s.method] || { name: s.method, paper: null };
      return { name: m.name, paper: m.paper ? m.paper[key] : null, ours: s[key] };
    });
    const top = Math.max(1, ...rows.flatMap((r) => [r.paper || 0, r.ours || 0])) * 1.18;
    const y = (v) => y1 - (v / top) * (y1 - y0);
    g.fillStyle = '#222';
    g.textAlign = 'center';
    g.fillText(`${title} (${unit})`, (x0 + x1) / 2, 14);
    g.strokeStyle = '#888';
    g.beginPath();
    g.moveTo(x0, y0);
    g.lineTo(x0, y1);
    g.lineTo(x1, y1);
    g.stroke();
    g.textAlign = 'right';
    g.fillStyle = '#555';
    for (const v of [0, top / 2.36, top / 1.18]) g.fillText(v.toFixed(0), x0 - 4, y(v) + 4);
    const slot = (x1 - x0) / Math.max(1, rows.length);
    rows.forEach((r, i) => {
      const sx = x0 + i * slot;
      const bw = Math.min(34, slot * 0.34);
      const bar = (v, off, color) => {
        if (v == null) return;
        g.fillStyle = color;
        g.fillRect(sx + off, y(v), bw, y1 - y(v));
        g.fillStyle = '#222';
        g.textAlign = 'center';
        g.fillText(v.toFixed(v < 1 ? 2 : v < 10 ? 1 : 0), sx + off + bw / 2, y(v) - 3);
        bars++;
      };
      const mid = sx + slot / 2;
      bar(r.paper, mid - sx - bw - 2, PAPER);
      bar(r.ours, mid - sx + 2, OURS);
      g.fillStyle = '#222';
      g.textAlign = 'center';
      g.fillText(r.name, mid, y1 + 14, slot - 4);
    });
  });
  g.textAlign = 'left';
  g.fillStyle = PAPER;
  g.fillRect(8, H - 12, 10, 8);
  g.fillStyle = '#222';
  g.fillText("the paper's physical cell", 22, H - 4);
  g.fillStyle = OURS;
  g.fillRect(190, H - 12, 10, 8);
  g.fillStyle = '#222';
  g.fillText('twinarm on the twin', 204, H - 4);
  return bars;
}

const esc = (t) => String(t).replace(/&/g, '&amp;').replace(/</g, '&lt;');
const mm = (v) => (v == null ? '-' : `${v.toFixed(1)} mm`);

// an execution_done message's outcome: `text` for the status line,
// `gripped` (null: no world, or not completed), `placingMm` (the rear
// camera's placing error; null: not measured)
export function executionOutcome(done) {
  if (!done.completed) return { text: 'the execution ended without completing', gripped: null, placingMm: null };
  const w = done.world;
  if (!w) return { text: 'placed as planned (no emulated cell to measure it in)', gripped: null, placingMm: null };
  const placingMm = w.placing_error_camera_mm;
  if (!w.gripped) return { text: `gripped: no; not placed: ${w.failure}`, gripped: false, placingMm: null };
  const text = placingMm == null
    ? `gripped: yes; ${w.failure || 'not measured'}`
    : `gripped: yes; placing error (rear camera) ${mm(placingMm)}`;
  return { text, gripped: true, placingMm };
}

// this page's executions as a table: cube, gripped, where the cube rests,
// the rear camera's placing error, the result
export function executionsHtml(list) {
  const head = ['cube', 'gripped', 'rests at (x, y, bottom) m', 'placing error (rear camera)', 'result'];
  const rows = list.map((d) => {
    const w = d.world;
    const at = w && w.placed_xy_m ? `${w.placed_xy_m.map((v) => v.toFixed(3)).join(', ')}, ${w.placed_bottom_z_m.toFixed(3)}` : '-';
    const gripped = !d.completed || !w ? '-' : (w.gripped ? 'yes' : 'no');
    return [d.cube, gripped, at, w ? mm(w.placing_error_camera_mm) : '-', d.result || ''];
  });
  return '<table class="md executions"><tr>' + head.map((h) => `<th>${h}</th>`).join('') + '</tr>'
    + rows.map((r) => `<tr>${r.map((c) => `<td>${esc(c)}</td>`).join('')}</tr>`).join('') + '</table>';
}
