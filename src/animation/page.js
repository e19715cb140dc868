// The animation player. DATA (defined just before this script) holds the frames:
// t[i]; cursor, and each run's pivot and tilt, as flat [a0, b0, a1, b1, ...] arrays.
(function () {
  "use strict";
  const D = DATA;
  const n = D.t.length;
  const L = D.L;
  const T0 = D.t[0];
  const T1 = D.t[n - 1];
  const COLOUR = {
    pivot: "#0072B2",
    com: "#D55E00",
    cursor: "#009E73",
    beam: "#222222",
    fallen: "#999999",
    grid: "#e4e4e4",
    axis: "#bbbbbb",
    text: "#555555",
  };

  // The last frame at or before time `t` (0 if none): binary search over the frame times.
  function frameAt(t) {
    if (!(t >= D.t[0])) return 0;
    let lo = 0, hi = n - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (D.t[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  const runs = D.runs.map(function (r) {
    return {
      name: r.name,
      fell: r.fell,
      lastFrame: r.fell === null ? n - 1 : frameAt(r.fell),
      pivot: r.pivot,
      tilt: r.tilt,
    };
  });

  // The pose of `run` at frame `i`, frozen at its fall: pivot (x, y) and the top's offset
  // (2X, 2Y, 2Z) from it, with the tilt clamped to the beam length.
  function pose(run, i) {
    const j = Math.min(i, run.lastFrame);
    const x = run.pivot[2 * j], y = run.pivot[2 * j + 1];
    let X = run.tilt[2 * j], Y = run.tilt[2 * j + 1];
    const r = Math.hypot(X, Y);
    if (r > L) { X *= L / r; Y *= L / r; }
    const Z = Math.sqrt(Math.max(0, L * L - X * X - Y * Y));
    return { j: j, x: x, y: y, X: X, Y: Y, Z: Z, frozen: i > run.lastFrame };
  }

  // A round grid step giving about `count` lines over `span`.
  function niceStep(span, count) {
    const raw = span / count;
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const m = raw / p;
    return p * (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10);
  }

  function fmt(v, step) {
    const d = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
    return (Math.abs(v) < step * 1e-6 ? 0 : v).toFixed(d);
  }

  // The top view's world window: everything any run or the cursor reaches, padded.
  const bounds = (function () {
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    function add(x, y) {
      if (x < x0) x0 = x; if (x > x1) x1 = x;
      if (y < y0) y0 = y; if (y > y1) y1 = y;
    }
    for (let i = 0; i < n; i++) add(D.cursor[2 * i], D.cursor[2 * i + 1]);
    runs.forEach(function (r) {
      for (let i = 0; i < n; i++) {
        const p = pose(r, i);
        add(p.x, p.y);
        add(p.x + 2 * p.X, p.y + 2 * p.Y);
      }
    });
    const pad = 0.08 * Math.max(x1 - x0, y1 - y0) + 0.25 * L;
    return { x0: x0 - pad, x1: x1 + pad, y0: y0 - pad, y1: y1 + pad };
  })();

  // Page structure: one column per run, each with a top and a perspective canvas.
  const columns = document.getElementById("columns");
  const views = runs.map(function (r) {
    const col = document.createElement("div");
    col.className = "column";
    const h = document.createElement("h2");
    h.textContent = r.name;
    const status = document.createElement("div");
    status.className = "status";
    status.textContent = r.fell === null ? "stayed up" : "fell at t = " + r.fell.toFixed(3) + " s";
    const top = document.createElement("canvas");
    const persp = document.createElement("canvas");
    const cap1 = document.createElement("div");
    cap1.className = "caption";
    cap1.textContent = "top view (x, y): pivot path, centre-of-mass path, cursor +, beam";
    const cap2 = document.createElement("div");
    cap2.className = "caption";
    cap2.textContent = "perspective: cart, beam and cursor on a ground grid that moves with the pivot";
    col.append(h, status, top, cap1, persp, cap2);
    columns.appendChild(col);
    return { run: r, top: top, persp: persp, status: status };
  });

  function sizeCanvas(c, w, h) {
    const dpr = window.devicePixelRatio || 1;
    c.width = Math.round(w * dpr);
    c.height = Math.round(h * dpr);
    c.style.width = w + "px";
    c.style.height = h + "px";
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.cssW = w;
    c.cssH = h;
  }

  function layout() {
    const avail = Math.max(260, (document.body.clientWidth - 24) / runs.length - 24);
    const w = Math.min(560, avail);
    const aspect = (bounds.y1 - bounds.y0) / (bounds.x1 - bounds.x0);
    views.forEach(function (v) {
      sizeCanvas(v.top, w, Math.max(0.5 * w, Math.min(1.1 * w, w * aspect)));
      sizeCanvas(v.persp, w, 0.62 * w);
    });
  }

  function polyline(g, pts, map) {
    g.beginPath();
    for (let k = 0; k < pts.length; k++) {
      const s = map(pts[k][0], pts[k][1]);
      if (k === 0) g.moveTo(s[0], s[1]); else g.lineTo(s[0], s[1]);
    }
    g.stroke();
  }

  function cross(g, s, r) {
    g.beginPath();
    g.moveTo(s[0] - r, s[1]); g.lineTo(s[0] + r, s[1]);
    g.moveTo(s[0], s[1] - r); g.lineTo(s[0], s[1] + r);
    g.stroke();
  }

  function drawTop(v, i) {
    const c = v.top, g = c.getContext("2d"), W = c.cssW, H = c.cssH, m = 28;
    const sx = (W - 2 * m) / (bounds.x1 - bounds.x0), sy = (H - 2 * m) / (bounds.y1 - bounds.y0);
    const s = Math.min(sx, sy);
    const cx = W / 2, cy = H / 2;
    const mx = (bounds.x0 + bounds.x1) / 2, my = (bounds.y0 + bounds.y1) / 2;
    const map = function (x, y) { return [cx + (x - mx) * s, cy - (y - my) * s]; };
    g.clearRect(0, 0, W, H);
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
    // Grid with labels in metres.
    const step = niceStep(Math.max(W, H) / s, 8);
    const vx0 = mx - cx / s, vx1 = mx + cx / s, vy0 = my - cy / s, vy1 = my + cy / s;
    g.lineWidth = 1; g.font = "11px sans-serif"; g.fillStyle = COLOUR.text;
    // Lines at integer multiples of the step, so that rounding does not accumulate.
    for (let k = Math.ceil(vx0 / step); k * step <= vx1; k++) {
      const x = k * step, a = map(x, vy0), b = map(x, vy1);
      g.strokeStyle = Math.abs(x) < step / 2 ? COLOUR.axis : COLOUR.grid;
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
      if (a[0] > 34) g.fillText(fmt(x, step), a[0] + 2, H - 4);
    }
    for (let k = Math.ceil(vy0 / step); k * step <= vy1; k++) {
      const y = k * step, a = map(vx0, y), b = map(vx1, y);
      g.strokeStyle = Math.abs(y) < step / 2 ? COLOUR.axis : COLOUR.grid;
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
      if (a[1] < H - 18) g.fillText(fmt(y, step), 3, a[1] - 2);
    }
    // The whole desired path, faint, then the trails so far.
    const desired = [];
    for (let k = 0; k < n; k++) desired.push([D.cursor[2 * k], D.cursor[2 * k + 1]]);
    g.setLineDash([5, 4]); g.strokeStyle = COLOUR.cursor; g.globalAlpha = 0.35; g.lineWidth = 1.5;
    polyline(g, desired, map);
    g.setLineDash([]); g.globalAlpha = 1;
    const p = pose(v.run, i);
    const piv = [], com = [];
    for (let k = 0; k <= p.j; k++) {
      const q = pose(v.run, k);
      piv.push([q.x, q.y]);
      com.push([q.x + q.X, q.y + q.Y]);
    }
    g.lineWidth = 2; g.strokeStyle = COLOUR.pivot; polyline(g, piv, map);
    g.lineWidth = 1.5; g.strokeStyle = COLOUR.com; polyline(g, com, map);
    // The beam seen from above, the cart, the centre of mass, the cursor.
    const a = map(p.x, p.y), b = map(p.x + 2 * p.X, p.y + 2 * p.Y), cm = map(p.x + p.X, p.y + p.Y);
    g.lineCap = "round";
    g.strokeStyle = p.frozen ? COLOUR.fallen : COLOUR.beam; g.lineWidth = 4;
    g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
    g.lineCap = "butt";
    g.fillStyle = COLOUR.pivot; g.fillRect(a[0] - 5, a[1] - 5, 10, 10);
    g.fillStyle = COLOUR.com; g.beginPath(); g.arc(cm[0], cm[1], 4, 0, 2 * Math.PI); g.fill();
    g.strokeStyle = COLOUR.cursor; g.lineWidth = 2.5;
    cross(g, map(D.cursor[2 * i], D.cursor[2 * i + 1]), 8);
    legend(g, [["pivot", COLOUR.pivot], ["centre of mass", COLOUR.com], ["cursor", COLOUR.cursor]], W);
    if (p.frozen) banner(g, W, "fallen");
  }

  function legend(g, items, W) {
    g.font = "12px sans-serif";
    let x = W - 8;
    for (let k = items.length - 1; k >= 0; k--) {
      const w = g.measureText(items[k][0]).width;
      x -= w;
      g.fillStyle = COLOUR.text; g.fillText(items[k][0], x, 16);
      x -= 14;
      g.fillStyle = items[k][1]; g.fillRect(x, 8, 10, 10);
      x -= 12;
    }
  }

  function banner(g, W, text) {
    g.font = "bold 14px sans-serif";
    g.fillStyle = "#b00020";
    g.fillText(text, 10, 20);
  }

  // The perspective camera: looks at the pivot's point at height L from azimuth AZ and
  // elevation EL, DIST away, with SCALE pixels per metre at that distance.
  const AZ = -2.2, EL = 0.38, DIST = 9 * L;
  function camera(W, H, tx, ty) {
    const ca = Math.cos(AZ), sa = Math.sin(AZ), ce = Math.cos(EL), se = Math.sin(EL);
    const f = (H / (4.2 * L)) * DIST;
    return function (x, y, z) {
      const rx = x - tx, ry = y - ty, rz = z - L;
      const right = -sa * rx + ca * ry;
      const up = -se * ca * rx - se * sa * ry + ce * rz;
      const back = ce * ca * rx + ce * sa * ry + se * rz;
      const depth = Math.max(0.05 * DIST, DIST - back);
      return [W / 2 + f * right / depth, H * 0.55 - f * up / depth];
    };
  }

  function line3(g, P, a, b) {
    const s = P(a[0], a[1], a[2]), e = P(b[0], b[1], b[2]);
    g.beginPath(); g.moveTo(s[0], s[1]); g.lineTo(e[0], e[1]); g.stroke();
  }

  function drawPersp(v, i) {
    const c = v.persp, g = c.getContext("2d"), W = c.cssW, H = c.cssH;
    const p = pose(v.run, i);
    const P = camera(W, H, p.x, p.y);
    g.clearRect(0, 0, W, H);
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
    // Ground grid around the pivot, on multiples of the step so that it slides as the cart moves.
    const step = niceStep(2 * L, 1), R = 7 * L;
    const kx0 = Math.floor((p.x - R) / step), kx1 = Math.ceil((p.x + R) / step);
    const ky0 = Math.floor((p.y - R) / step), ky1 = Math.ceil((p.y + R) / step);
    g.strokeStyle = "#d8d8d8"; g.lineWidth = 1;
    for (let k = kx0; k <= kx1; k++) line3(g, P, [k * step, ky0 * step, 0], [k * step, ky1 * step, 0]);
    for (let k = ky0; k <= ky1; k++) line3(g, P, [kx0 * step, k * step, 0], [kx1 * step, k * step, 0]);
    // The cursor on the ground.
    const cxd = D.cursor[2 * i], cyd = D.cursor[2 * i + 1], r = 0.25 * L;
    g.strokeStyle = COLOUR.cursor; g.lineWidth = 2.5;
    line3(g, P, [cxd - r, cyd, 0], [cxd + r, cyd, 0]);
    line3(g, P, [cxd, cyd - r, 0], [cxd, cyd + r, 0]);
    // The beam's shadow straight below it.
    const top = [p.x + 2 * p.X, p.y + 2 * p.Y, 2 * p.Z];
    g.strokeStyle = "rgba(0,0,0,0.15)"; g.lineWidth = 5;
    line3(g, P, [p.x, p.y, 0], [top[0], top[1], 0]);
    // The cart: a square on the ground.
    const h = 0.18 * L;
    const corners = [[-h, -h], [h, -h], [h, h], [-h, h]].map(function (d) {
      return P(p.x + d[0], p.y + d[1], 0);
    });
    g.fillStyle = COLOUR.pivot;
    g.beginPath();
    corners.forEach(function (s, k) { if (k === 0) g.moveTo(s[0], s[1]); else g.lineTo(s[0], s[1]); });
    g.closePath(); g.fill();
    // The beam and its centre of mass.
    g.strokeStyle = p.frozen ? COLOUR.fallen : COLOUR.beam; g.lineWidth = 7; g.lineCap = "round";
    line3(g, P, [p.x, p.y, 0], top);
    g.lineCap = "butt";
    const cm = P(p.x + p.X, p.y + p.Y, p.Z);
    g.fillStyle = COLOUR.com; g.beginPath(); g.arc(cm[0], cm[1], 6, 0, 2 * Math.PI); g.fill();
    g.font = "12px sans-serif"; g.fillStyle = COLOUR.text;
    const tiltDeg = Math.asin(Math.min(1, Math.hypot(p.X, p.Y) / L)) * 180 / Math.PI;
    g.fillText("tilt " + tiltDeg.toFixed(2) + "\u00b0   pivot (" + p.x.toFixed(3) + ", " + p.y.toFixed(3) + ") m", 8, H - 8);
    if (p.frozen) banner(g, W, "fallen");
  }

  // Playback state: the simulated time shown, whether it advances, and how fast.
  const playBtn = document.getElementById("play");
  const slider = document.getElementById("slider");
  const speedSel = document.getElementById("speed");
  const timeOut = document.getElementById("time");
  slider.max = String(n - 1);
  let now = T0, playing = false, lastTs = null, shown = -1;

  function render(force) {
    const i = frameAt(now);
    timeOut.textContent = "t = " + D.t[i].toFixed(2) + " s of " + T1.toFixed(2) + " s";
    if (i === shown && !force) return;
    shown = i;
    slider.value = String(i);
    views.forEach(function (v) {
      drawTop(v, i);
      drawPersp(v, i);
      v.status.classList.toggle("down", v.run.fell !== null && D.t[i] >= v.run.fell);
    });
  }

  function tick(ts) {
    if (!playing) return;
    if (lastTs !== null) now += ((ts - lastTs) / 1000) * Number(speedSel.value);
    lastTs = ts;
    if (now >= T1) { now = T1; setPlaying(false); }
    render(false);
    if (playing) requestAnimationFrame(tick);
  }

  function setPlaying(on) {
    if (on && now >= T1) now = T0;
    playing = on;
    playBtn.textContent = on ? "Pause" : "Play";
    lastTs = null;
    if (on) requestAnimationFrame(tick);
  }

  playBtn.addEventListener("click", function () { setPlaying(!playing); });
  slider.addEventListener("input", function () { now = D.t[Number(slider.value)]; render(false); });
  document.addEventListener("keydown", function (e) {
    if (e.key === " " && e.target.tagName !== "SELECT") { e.preventDefault(); setPlaying(!playing); }
  });
  window.addEventListener("resize", function () { layout(); render(true); });

  // `#t=12.5` opens the page paused at that time; otherwise it plays from the start.
  const m = /(?:^#|&)t=([-0-9.eE+]+)/.exec(window.location.hash);
  layout();
  if (m && isFinite(Number(m[1]))) {
    now = Math.min(T1, Math.max(T0, Number(m[1])));
    render(true);
  } else {
    render(true);
    setPlaying(true);
  }
})();
