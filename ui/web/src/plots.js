// Joint and following-error plots of an execution, on 2D canvases: fed
// with the live states while a motion runs, kept after it ends.
const JOINT_COLORS = ['#d62728', '#1f77b4', '#2ca02c', '#9467bd', '#ff7f0e', '#17becf'];

export class ExecutionPlots {
  constructor(jointsCanvas, errorCanvas) {
    this.jc = jointsCanvas;
    this.ec = errorCanvas;
    this.samples = [];
  }

  reset() {
    this.samples = [];
    this.draw();
  }

  // s: a live state (t_s, joints, setpoint)
  add(s) {
    if (s.t_s == null || !s.joints || !s.setpoint) return;
    const err = Math.max(...s.joints.map((q, i) => Math.abs(q - s.setpoint[i])));
    this.samples.push({ t: s.t_s, q: s.joints.slice(), err });
    // drawn once per animation frame, however many states came
    if (!this.pending) {
      this.pending = true;
      requestAnimationFrame(() => { this.pending = false; this.draw(); });
    }
  }

  draw() {
    const n = this.samples.length;
    const t1 = n ? Math.max(this.samples[n - 1].t, 1e-3) : 1;
    plot(this.jc, t1, this.samples.map((s) => s.q), 'joints (rad)', JOINT_COLORS);
    plot(this.ec, t1, this.samples.map((s) => [s.err * 1e3]), '|setpoint - measured| max (mrad)', ['#333'], 0);
    this.jc.dataset.samples = n;
    this.ec.dataset.samples = n;
  }
}

function plot(canvas, t1, rows, title, colors, yMinFixed) {
  const g = canvas.getContext('2d');
  if (!g) return;
  const [w, h] = [canvas.width, canvas.height];
  g.clearRect(0, 0, w, h);
  g.fillStyle = '#fff';
  g.fillRect(0, 0, w, h);
  g.fillStyle = '#333';
  g.font = '10px sans-serif';
  g.fillText(title, 4, 10);
  if (!rows.length) {
    g.fillText('no execution yet', 4, h / 2);
    return;
  }
  let lo = Infinity;
  let hi = -Infinity;
  for (const r of rows) for (const v of r) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (yMinFixed !== undefined) lo = yMinFixed;
  if (hi - lo < 1e-9) hi = lo + 1;
  const x = (k) => 30 + (w - 34) * (rows.length > 1 ? k / (rows.length - 1) : 0);
  const y = (v) => h - 12 - (h - 26) * (v - lo) / (hi - lo);
  g.fillText(hi.toFixed(2), 2, 22);
  g.fillText(lo.toFixed(2), 2, h - 12);
  g.fillText(`${t1.toFixed(2)} s`, w - 40, h - 2);
  const dims = rows[0].length;
  for (let j = 0; j < dims; j++) {
    g.strokeStyle = colors[j % colors.length];
    g.beginPath();
    rows.forEach((r, k) => (k ? g.lineTo(x(k), y(r[j])) : g.moveTo(x(k), y(r[j]))));
    g.stroke();
  }
}
