// The wheel and the ball, to scale (docs/dashboard.md): the same drawing as
// ballwheel-sim animate's frames (host_sim/src/rig/animate.cpp keeps its
// geometry and colours). Angles counter-clockwise positive from the vertical
// (docs/model-and-controller.md): theta1 the ball's position, theta2 the
// wheel's. The ball rolls without slipping: its own angle is
// ((R + r) theta1 - R theta2) / r.
"use strict";

const Wheel = (() => {
  const COLORS = {
    wheel: "#c9ced6", rim: "#5a6472", spoke: "#8a93a0", mark: "#c9302c",
    ball: "#2f6fd6", ballWarn: "#e0a100", ballDanger: "#c9302c", ghost: "rgba(120,120,120,0.45)",
    bar: "#2f6fd6", barSat: "#c9302c", text: "#1d2430", muted: "#6b7380", grid: "#e3e6ea",
  };

  /// N relative to the ball's weight: below this the drawing warns (amber), then red.
  const WARN = 0.5, DANGER = 0.2;

  function ballColor(n, weight) {
    if (!(weight > 0)) return COLORS.ball;
    const f = n / weight;
    return f < DANGER ? COLORS.ballDanger : f < WARN ? COLORS.ballWarn : COLORS.ball;
  }

  /// s: {th1, th2, u, N}; g: {R, r, weight, vmax}; ghost: the overlay's s or null.
  function draw(ctx, W, H, s, g, ghost) {
    ctx.save();
    ctx.clearRect(0, 0, W, H);
    const R = g.R, r = g.r;
    // As large as fits: the ball on top under the numbers, the wheel above the voltage bar.
    const scale = Math.min(W * 0.62 / (2 * (R + 2 * r)), (H - 110) / (2 * R + 2 * r));
    const cx = W * 0.46, cy = H - 60 - R * scale;
    const px = (m) => m * scale;

    // The wheel: disc, rim, spokes and the red mark turning with theta2.
    ctx.beginPath();
    ctx.arc(cx, cy, px(R), 0, 2 * Math.PI);
    ctx.fillStyle = COLORS.wheel;
    ctx.fill();
    ctx.lineWidth = 3;
    ctx.strokeStyle = COLORS.rim;
    ctx.stroke();
    ctx.lineWidth = 2;
    ctx.strokeStyle = COLORS.spoke;
    for (let i = 0; i < 3; ++i) {
      const a = s.th2 + i * Math.PI / 3;
      ctx.beginPath();
      ctx.moveTo(cx + px(R) * 0.92 * Math.sin(a), cy + px(R) * 0.92 * Math.cos(a));
      ctx.lineTo(cx - px(R) * 0.92 * Math.sin(a), cy - px(R) * 0.92 * Math.cos(a));
      ctx.stroke();
    }
    ctx.beginPath();
    ctx.arc(cx, cy, px(R) * 0.08, 0, 2 * Math.PI);
    ctx.fillStyle = COLORS.rim;
    ctx.fill();
    const mark = (a, color, width) => {
      ctx.beginPath();
      ctx.moveTo(cx - px(R) * 0.55 * Math.sin(a), cy - px(R) * 0.55 * Math.cos(a));
      ctx.lineTo(cx - px(R) * 0.98 * Math.sin(a), cy - px(R) * 0.98 * Math.cos(a));
      ctx.strokeStyle = color;
      ctx.lineWidth = width;
      ctx.stroke();
    };
    if (ghost) mark(ghost.th2, COLORS.ghost, 5);
    mark(s.th2, COLORS.mark, 5);

    // The ball on the rim.
    const ball = (st, fill, alpha) => {
      const bx = cx - px(R + r) * Math.sin(st.th1), by = cy - px(R + r) * Math.cos(st.th1);
      ctx.globalAlpha = alpha;
      ctx.beginPath();
      ctx.arc(bx, by, px(r), 0, 2 * Math.PI);
      ctx.fillStyle = fill;
      ctx.fill();
      const spin = ((R + r) * st.th1 - R * st.th2) / r;
      ctx.beginPath();
      ctx.moveTo(bx, by);
      ctx.lineTo(bx - px(r) * 0.9 * Math.sin(spin), by - px(r) * 0.9 * Math.cos(spin));
      ctx.strokeStyle = "#ffffff";
      ctx.lineWidth = 2;
      ctx.stroke();
      ctx.globalAlpha = 1;
    };
    if (ghost) ball(ghost, COLORS.ghost, 1);
    ball(s, ballColor(s.N, g.weight), 1);

    // The vertical through the centre: theta1 = 0.
    ctx.setLineDash([4, 4]);
    ctx.strokeStyle = COLORS.grid;
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(cx, cy - px(R + 2.6 * r));
    ctx.lineTo(cx, cy);
    ctx.stroke();
    ctx.setLineDash([]);

    // The motor voltage: a bar from the centre, full width at +-vmax.
    const bw = W * 0.7, bx0 = W * 0.08, byb = H - 34;
    ctx.fillStyle = COLORS.grid;
    ctx.fillRect(bx0, byb, bw, 12);
    const f = Math.max(-1, Math.min(1, s.u / (g.vmax || 20)));
    ctx.fillStyle = Math.abs(f) >= 0.999 ? COLORS.barSat : COLORS.bar;
    ctx.fillRect(bx0 + bw / 2, byb, f * bw / 2, 12);
    ctx.fillStyle = COLORS.text;
    ctx.fillRect(bx0 + bw / 2 - 1, byb - 3, 2, 18);
    ctx.font = "13px 'DejaVu Sans', sans-serif";
    ctx.fillText(`u = ${s.u.toFixed(2)} V`, bx0, byb - 6);
    ctx.fillStyle = COLORS.muted;
    ctx.fillText(`\u00b1${(g.vmax || 20).toFixed(0)} V`, bx0 + bw - 40, byb - 6);

    // The normal force: a gauge of N / (m g), amber then red near separation.
    const gx = W - 44, gy = 40, gh = H - 120;
    ctx.fillStyle = COLORS.grid;
    ctx.fillRect(gx, gy, 16, gh);
    const nf = g.weight > 0 ? Math.max(0, Math.min(1.5, s.N / g.weight)) / 1.5 : 0;
    ctx.fillStyle = ballColor(s.N, g.weight);
    ctx.fillRect(gx, gy + gh * (1 - nf), 16, gh * nf);
    ctx.fillStyle = COLORS.muted;
    ctx.fillRect(gx - 4, gy + gh * (1 - 1 / 1.5), 24, 1);
    ctx.fillRect(gx - 4, gy + gh * (1 - WARN / 1.5), 24, 1);
    ctx.fillStyle = COLORS.text;
    ctx.fillText("N", gx + 3, gy - 8);
    ctx.fillText(`${s.N.toFixed(3)} N`, gx - 40, gy + gh + 18);
    ctx.fillStyle = COLORS.muted;
    ctx.fillText("mg", gx - 28, gy + gh * (1 - 1 / 1.5) + 4);

    // The numbers.
    ctx.fillStyle = COLORS.text;
    ctx.font = "14px 'DejaVu Sans Mono', monospace";
    ctx.fillText(`\u03b81 = ${s.th1.toFixed(4)} rad`, 12, 22);
    ctx.fillText(`\u03b82 = ${s.th2.toFixed(4)} rad`, 12, 42);
    if (ghost) {
      ctx.fillStyle = COLORS.muted;
      ctx.fillText(`B \u03b81 = ${ghost.th1.toFixed(4)}`, 12, 62);
    }
    ctx.restore();
  }

  return { draw, COLORS };
})();
