// The figure-eight wizard's coverage spheres: one per sensor, its direction cells (the same
// Fibonacci cells the server counts) turning green as the field is seen from that direction.

/** n near-equal-area unit directions, in the server's order (estimator/calibration/iron_fit). */
function cells(n) {
  const out = [];
  for (let i = 0; i < n; i++) {
    const z = 1 - (2 * (i + 0.5)) / n, r = Math.sqrt(1 - z * z), phi = Math.PI * (3 - Math.sqrt(5)) * (i + 0.5);
    out.push([r * Math.cos(phi), r * Math.sin(phi), z]);
  }
  return out;
}

/** A slowly turning sphere on a canvas; `update(directions)` marks the visited cells. */
export class CoverageSphere {
  constructor(canvas, n = 100) {
    this.canvas = canvas;
    this.centres = cells(n);
    this.visited = new Uint8Array(n);
    this.yaw = 0.6;
    this.draw();
  }

  update(directions) {
    for (const d of directions || []) {
      let best = 0, dot = -2;
      this.centres.forEach((c, i) => { const v = c[0] * d[0] + c[1] * d[1] + c[2] * d[2]; if (v > dot) { dot = v; best = i; } });
      this.visited[best] = 1;
    }
    this.canvas.dataset.visited = String(this.visited.reduce((a, b) => a + b, 0));
  }

  /** Draws the sphere turned by `yaw` about z and tilted towards the viewer. */
  draw() {
    const c = this.canvas, ctx = c.getContext("2d");
    const w = c.width, h = c.height, r = Math.min(w, h) * 0.42, cx = w / 2, cy = h / 2;
    ctx.clearRect(0, 0, w, h);
    const grad = ctx.createRadialGradient(cx - r * 0.3, cy - r * 0.3, r * 0.1, cx, cy, r);
    grad.addColorStop(0, "#ffffff"); grad.addColorStop(1, "#d9dee6");
    ctx.fillStyle = grad; ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "#99a"; ctx.stroke();
    const cy_ = Math.cos(this.yaw), sy = Math.sin(this.yaw), tilt = 0.45, ct = Math.cos(tilt), st = Math.sin(tilt);
    const pts = this.centres.map(([x, y, z], i) => {
      const x1 = cy_ * x - sy * y, y1 = sy * x + cy_ * y;  // about z
      const y2 = ct * y1 - st * z, z2 = st * y1 + ct * z;  // tilt about the screen's x
      return { sx: cx + r * x1, sy: cy - r * z2, depth: y2, seen: this.visited[i] };
    }).sort((a, b) => b.depth - a.depth);  // far side first
    for (const p of pts) {
      const front = p.depth < 0, size = r * (front ? 0.13 : 0.08);
      ctx.globalAlpha = front ? 1 : 0.35;
      ctx.fillStyle = p.seen ? "#2a9d8f" : "#c3c8d0";
      ctx.beginPath(); ctx.arc(p.sx, p.sy, size, 0, 2 * Math.PI); ctx.fill();
    }
    ctx.globalAlpha = 1;
  }
}

/** Turns every sphere a little each animation frame until `stop()` is called. */
export function spin(spheres) {
  let running = true;
  const step = () => {
    if (!running) return;
    for (const s of spheres()) { s.yaw += 0.01; s.draw(); }
    requestAnimationFrame(step);
  };
  requestAnimationFrame(step);
  return { stop() { running = false; } };
}
