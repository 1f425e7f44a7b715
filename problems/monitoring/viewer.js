// The mission viewer's engine (problems/monitoring/viewer.py puts it in the page once).
//
// Every Bokeh callback of the page calls window.ptrViewer with the page's models.
// The mission's numbers are in <script id="ptr-mission-data" type="application/json">:
//   ugv:     knots of the integrated UGV path (18): t, x, y, vx, vy, theta; cubic Hermite between
//            knots (problems/monitoring/display.py), the later knot at a repeated time (a node).
//   sorties: instants t_l, t_b, t_e, t_r, target p_m, and the launch (L) and recovery (R) legs as the
//            plan gives them: the double integrator (3) with first-order-hold accelerations, evaluated
//            exactly from the start point of each step, as problems/monitoring/figures.py does.
//   by_uav:  for each UAV, its sorties by t_l. energy: for each UAV and each of its sorties, the
//            flight energy (5) since launch (t, e).
//   run:     (a simulated run only, problems/monitoring/run_record.py) the UGV's actual samples (t, x, y,
//            theta; linear between them; null when it is on its plan) and per sortie index the actual end of
//            monitoring t_d, departure t_leave, the flown path F (t, x, y; linear between samples), the energy
//            spent E (t, e; flight and monitoring draw), how it returned and whether its rendezvous was lost.
//            The UGV and the UAVs then move as they did in the run; the planned UGV is a second marker.
(function () {
  "use strict";

  let D = null;      // the mission's data
  let M = null;      // the page's Bokeh models
  let playing = false;
  let lastFrame = null;
  let current = null;

  function data() {
    if (D === null) {
      D = JSON.parse(document.getElementById("ptr-mission-data").textContent);
    }
    return D;
  }

  // Last index i with arr[i] <= t (-1 if none): at a repeated value, the later one.
  function lastAtOrBefore(arr, t) {
    let lo = 0, hi = arr.length - 1, found = -1;
    while (lo <= hi) {
      const mid = (lo + hi) >> 1;
      if (arr[mid] <= t) { found = mid; lo = mid + 1; } else { hi = mid - 1; }
    }
    return found;
  }

  function clamp(t, lo, hi) { return Math.min(Math.max(t, lo), hi); }

  // Linear interpolation of the samples (t, and the columns named) at time t, clamped to their span.
  function sampled(c, t, names) {
    const n = c.t.length, out = {};
    if (n === 0) { return null; }
    t = clamp(t, c.t[0], c.t[n - 1]);
    const k = clamp(lastAtOrBefore(c.t, t), 0, Math.max(n - 2, 0));
    const h = n > 1 ? c.t[k + 1] - c.t[k] : 0, w = h > 0 ? (t - c.t[k]) / h : (n > 1 && t >= c.t[k + 1] ? 1 : 0);
    for (const name of names) { out[name] = n > 1 ? c[name][k] + w * (c[name][k + 1] - c[name][k]) : c[name][0]; }
    return out;
  }

  function runOf() { return data().run || null; }

  // The UGV at time t: the simulated run's actual UGV when there is one, else its plan.
  function ugvAt(t) {
    const r = runOf();
    if (r === null || r.ugv === null) { return planUgvAt(t); }
    const g = r.ugv, n = g.t.length;
    const p = sampled(g, t, ["x", "y", "theta"]);
    const k = clamp(lastAtOrBefore(g.t, clamp(t, g.t[0], g.t[n - 1])), 0, n - 2);
    const h = g.t[k + 1] - g.t[k];
    const vx = h > 0 ? (g.x[k + 1] - g.x[k]) / h : 0, vy = h > 0 ? (g.y[k + 1] - g.y[k]) / h : 0;
    return {x: p.x, y: p.y, vx: vx, vy: vy, theta: p.theta};
  }

  // The planned UGV at time t: position and velocity of the Hermite cubic through the knots, heading.
  function planUgvAt(t) {
    const g = data().ugv, n = g.t.length;
    t = clamp(t, g.t[0], g.t[n - 1]);
    const i = lastAtOrBefore(g.t, t);
    if (i >= n - 1) {
      return {x: g.x[n - 1], y: g.y[n - 1], vx: g.vx[n - 1], vy: g.vy[n - 1], theta: g.theta[n - 1]};
    }
    const k = Math.max(i, 0), h = g.t[k + 1] - g.t[k], s = (t - g.t[k]) / h, s2 = s * s, s3 = s2 * s;
    const a = 2 * s3 - 3 * s2 + 1, b = (s3 - 2 * s2 + s) * h, c = -2 * s3 + 3 * s2, d = (s3 - s2) * h;
    const da = (6 * s2 - 6 * s) / h, db = 3 * s2 - 4 * s + 1, dc = (6 * s - 6 * s2) / h, dd = 3 * s2 - 2 * s;
    const vx = da * g.x[k] + db * g.vx[k] + dc * g.x[k + 1] + dd * g.vx[k + 1];
    const vy = da * g.y[k] + db * g.vy[k] + dc * g.y[k + 1] + dd * g.vy[k + 1];
    const speed = Math.hypot(vx, vy);
    const theta = speed > 0.05 ? Math.atan2(vy, vx) : g.theta[k] + s * (g.theta[k + 1] - g.theta[k]);
    return {
      x: a * g.x[k] + b * g.vx[k] + c * g.x[k + 1] + d * g.vx[k + 1],
      y: a * g.y[k] + b * g.vy[k] + c * g.y[k + 1] + d * g.vy[k + 1],
      vx: vx, vy: vy, theta: theta,
    };
  }

  // A UAV leg at time t: (3) under first-order hold, from the start point of the step containing t.
  function legAt(leg, t) {
    const n = leg.t.length;
    t = clamp(t, leg.t[0], leg.t[n - 1]);
    if (n === 1 || t >= leg.t[n - 1]) {
      return {x: leg.x[n - 1], y: leg.y[n - 1], vx: leg.vx[n - 1], vy: leg.vy[n - 1]};
    }
    const k = clamp(lastAtOrBefore(leg.t, t), 0, n - 2);
    const h = leg.t[k + 1] - leg.t[k], tau = t - leg.t[k];
    const jx = h > 0 ? (leg.ax[k + 1] - leg.ax[k]) / h : 0, jy = h > 0 ? (leg.ay[k + 1] - leg.ay[k]) / h : 0;
    const t2 = tau * tau / 2, t3 = tau * tau * tau / 6;
    return {
      x: leg.x[k] + leg.vx[k] * tau + leg.ax[k] * t2 + jx * t3,
      y: leg.y[k] + leg.vy[k] * tau + leg.ay[k] * t2 + jy * t3,
      vx: leg.vx[k] + leg.ax[k] * tau + jx * t2,
      vy: leg.vy[k] + leg.ay[k] * tau + jy * t2,
    };
  }

  // A UAV at time t in a simulated run: the phases by the run's times, the state from its flown path.
  function uavAtRun(i, t, ugv, r) {
    const d = data();
    let prev = null;
    for (const si of d.by_uav[i]) {
      const s = d.sorties[si], a = r.sorties[String(s.index)];
      if (a === undefined) { continue; }
      if (t < s.t_l) { return {phase: "on_ugv", next: s, prev: prev, state: ugv}; }
      if (t <= a.t_r) {
        const p = sampled(a.F, t, ["x", "y"]), k = clamp(lastAtOrBefore(a.F.t, t), 0, a.F.t.length - 2);
        const h = a.F.t[k + 1] - a.F.t[k];
        const state = {x: p.x, y: p.y, vx: h > 0 ? (a.F.x[k + 1] - a.F.x[k]) / h : 0,
                       vy: h > 0 ? (a.F.y[k + 1] - a.F.y[k]) / h : 0};
        const phase = t < s.t_b ? "launch" : (t < a.t_leave ? "monitoring" : "recovery");
        return {phase: phase, sortie: s, actual: a, state: state};
      }
      prev = s;
    }
    return {phase: "on_ugv", next: null, prev: prev, state: ugv};
  }

  // A UAV at time t: its phase, the sortie it flies (or the next / previous one), and its state.
  function uavAt(i, t, ugv) {
    const d = data();
    if (runOf() !== null) { return uavAtRun(i, t, ugv, runOf()); }
    let prev = null;
    for (const si of d.by_uav[i]) {
      const s = d.sorties[si];
      if (t < s.t_l) { return {phase: "on_ugv", next: s, prev: prev, state: ugv}; }
      if (t < s.t_b) { return {phase: "launch", sortie: s, state: legAt(s.L, t)}; }
      if (t < s.t_e) { return {phase: "monitoring", sortie: s, state: {x: s.pm[0], y: s.pm[1], vx: 0, vy: 0}}; }
      if (t <= s.t_r) { return {phase: "recovery", sortie: s, state: legAt(s.R, t)}; }
      prev = s;
    }
    return {phase: "on_ugv", next: null, prev: prev, state: ugv};
  }

  // The flight energy of UAV i since its launch, at time t within one of its sorties (else null); in a
  // simulated run, the energy it spent (flight and monitoring draw).
  function energyAt(i, t) {
    const r = runOf(), d = data();
    const curves = r === null ? d.energy[i]
      : d.by_uav[i].map(si => (r.sorties[String(d.sorties[si].index)] || {}).E).filter(c => c);
    for (const c of curves) {
      const n = c.t.length;
      if (n === 0 || t < c.t[0] || t > c.t[n - 1]) { continue; }
      const k = clamp(lastAtOrBefore(c.t, t), 0, n - 2);
      const h = c.t[k + 1] - c.t[k];
      return h > 0 ? c.e[k] + (t - c.t[k]) / h * (c.e[k + 1] - c.e[k]) : c.e[k + 1];
    }
    return null;
  }

  function f1(x) { return x.toFixed(1); }
  function f2(x) { return x.toFixed(2); }
  function target(s) { return "target " + s.target + " (cluster " + s.cluster + ")"; }
  function inS(dt) { return dt >= 60 ? Math.floor(dt / 60) + " min " + Math.round(dt % 60) + " s" : Math.round(dt) + " s"; }

  function runPhaseText(u, t) {
    const s = u.sortie, a = u.actual;
    switch (u.phase) {
      case "launch":
        return "to " + target(s) + ", on station at t_b = " + f1(s.t_b) + " s (in " + inS(s.t_b - t) + ")";
      case "monitoring":
        if (t < a.t_d) {
          return target(s) + ", monitoring until " + f1(a.t_d) + " s" + (a.early ? " (stops on energy)" : "")
            + ", leaves at " + f1(a.t_leave) + " s (planned t_e = " + f1(s.t_e) + " s)";
        }
        return target(s) + ", stopped monitoring at " + f1(a.t_d) + " s, on station until it leaves at "
          + f1(a.t_leave) + " s";
      default:
        return "from " + target(s) + " to the UGV (" + a.mode + "), rendezvous at t_r = " + f1(a.t_r) + " s"
          + (a.lost ? ": LOST (" + a.why + ")" : "");
    }
  }

  function phaseText(u, t) {
    const s = u.sortie;
    if (u.actual !== undefined) { return runPhaseText(u, t); }
    switch (u.phase) {
      case "launch":
        return "to " + target(s) + ", on station at t_b = " + f1(s.t_b) + " s (in " + inS(s.t_b - t) + ")";
      case "monitoring":
        return target(s) + ", " + inS(s.t_e - t) + " left of " + inS(s.t_e - s.t_b) + ", leaves at t_e = "
          + f1(s.t_e) + " s";
      case "recovery":
        return "from " + target(s) + " to the UGV, rendezvous at t_r = " + f1(s.t_r) + " s (in " + inS(s.t_r - t)
          + ")";
      default:
        if (u.next !== null && u.prev !== null) {
          return "since t_r = " + f1(u.prev.t_r) + " s; next launch at t_l = " + f1(u.next.t_l) + " s to "
            + target(u.next);
        }
        if (u.next !== null) {
          return "launch at t_l = " + f1(u.next.t_l) + " s (in " + inS(u.next.t_l - t) + ") to " + target(u.next);
        }
        if (u.prev !== null) { return "since t_r = " + f1(u.prev.t_r) + " s, all its sorties flown"; }
        return "no sortie in the plan";
    }
  }

  function readout(t, g, uavs, carried, plan) {
    const d = data(), sel = M.uav_pick.active;
    const rows = [];
    const speed = Math.hypot(g.vx, g.vy);
    rows.push('<tr data-vehicle="UGV"><td class="who"><span class="sw" style="background:' + d.colors.ugv
      + '"></span>UGV</td><td class="x">' + f2(g.x) + '</td><td class="y">' + f2(g.y) + '</td><td class="v">'
      + f2(speed) + '</td><td class="e"></td><td class="phase">' + (speed > 0.05 ? "driving" : "stopped")
      + (carried.length > 0 ? ", carrying UAV " + carried.join(", ") : "")
      + (plan !== null ? " (actual, run " + runOf().run + ")" : "") + "</td></tr>");
    if (plan !== null) {
      const off = Math.hypot(g.x - plan.x, g.y - plan.y);
      rows.push('<tr data-vehicle="UGV plan"><td class="who"><span class="sw" style="background:#fff;border:1px '
        + 'solid ' + d.colors.ugv + '"></span>plan</td><td class="x">' + f2(plan.x) + '</td><td class="y">'
        + f2(plan.y) + '</td><td class="v">' + f2(Math.hypot(plan.vx, plan.vy)) + '</td><td class="e"></td>'
        + '<td class="phase">the UGV\'s plan; actual ' + f1(off) + " m from it</td></tr>");
    }
    uavs.forEach(function (u, i) {
      const e = energyAt(i, t);
      rows.push('<tr data-vehicle="UAV ' + i + '" data-phase="' + u.phase + '"' + (i === sel ? ' class="sel"' : "")
        + '><td class="who"><span class="sw" style="background:' + d.colors[u.phase] + '"></span>UAV ' + i
        + '</td><td class="x">' + f2(u.state.x) + '</td><td class="y">' + f2(u.state.y) + '</td><td class="v">'
        + f2(Math.hypot(u.state.vx, u.state.vy)) + '</td><td class="e">' + (e === null ? "" : Math.round(e))
        + '</td><td class="phase"><b style="color:' + d.colors[u.phase] + '">' + d.phase_names[u.phase] + "</b> "
        + phaseText(u, t) + "</td></tr>");
    });
    const elapsed = t - d.T0, total = d.T_f - d.T0;
    return '<div class="ptr-readout"><div class="ptr-time">t = <span id="ptr-t">' + f2(t) + "</span> s"
      + ' <span class="dim">(T0 + ' + inS(elapsed) + ", " + Math.round(100 * elapsed / total) + " % of "
      + inS(total) + ")</span></div>"
      + "<table><thead><tr><th></th><th>x [m]</th><th>y [m]</th><th>|v| [m/s]</th><th>E [J]</th><th>phase</th>"
      + "</tr></thead><tbody>" + rows.join("") + "</tbody></table></div>";
  }

  function setTime(t) {
    if (M === null) { return; }
    const d = data();
    t = clamp(t, d.T0, d.T_f);
    const g = ugvAt(t);
    const uavs = [];
    for (let i = 0; i < d.by_uav.length; i++) { uavs.push(uavAt(i, t, g)); }
    const sel = M.uav_pick.active;
    const carried = uavs.map((u, i) => u.phase === "on_ugv" ? i : null).filter(i => i !== null);
    M.ugv_src.data = {x: [g.x], y: [g.y], angle: [g.theta - Math.PI / 2],
                      carried: [carried.length > 0 ? "UAV " + carried.join(" ") + " on board" : ""]};
    const cols = {x: [], y: [], color: [], size: [], width: [], label: [], phase: [], uav: [], alpha: []};
    uavs.forEach(function (u, i) {
      const carried = u.phase === "on_ugv";
      cols.x.push(u.state.x); cols.y.push(u.state.y);
      cols.color.push(d.colors[u.phase]);
      cols.size.push(carried ? 7 : (i === sel ? 17 : 12));
      cols.width.push(i === sel ? 3 : 1);
      cols.label.push(carried ? "" : String(i));
      cols.phase.push(d.phase_names[u.phase]);
      cols.uav.push(i);
      cols.alpha.push(carried ? 0.6 : 1.0);
    });
    M.uav_src.data = cols;
    const r = runOf(), plan = r !== null && r.ugv !== null ? planUgvAt(t) : null;
    if (plan !== null) {
      M.ugv_plan_src.data = {x: [plan.x], y: [plan.y], angle: [plan.theta - Math.PI / 2]};
    }
    M.readout.text = readout(t, g, uavs, carried, plan);
    for (const c of M.cursors) { c.location = t; }
    if (M.follow.active.length > 0) {
      for (const [r, c] of [[M.x_range, g.x], [M.y_range, g.y]]) {
        const w = r.end - r.start;
        r.have_updated_interactively = true;  // as a pan would: no auto-ranging back to the whole map
        r.setv({start: c - w / 2, end: c + w / 2});
      }
    }
    current = {t: t, ugv: g, uavs: uavs, plan: plan};
  }

  function speed() { return parseFloat(M.speed.value); }

  function frame(now) {
    if (!playing) { return; }
    if (lastFrame !== null) {
      const dt = Math.min((now - lastFrame) / 1000, 1.0);
      const t = M.slider.value + dt * speed();
      if (t >= data().T_f) {
        M.slider.value = data().T_f;
        stop();
        return;
      }
      M.slider.value = t;
    }
    lastFrame = now;
    window.requestAnimationFrame(frame);
  }

  function stop() {
    playing = false;
    lastFrame = null;
    if (M !== null) { M.play.label = "\u25B6 Play"; M.play.button_type = "success"; }
  }

  function play() {
    if (M.slider.value >= data().T_f) { M.slider.value = data().T0; }
    playing = true;
    lastFrame = null;
    M.play.label = "\u275A\u275A Pause";
    M.play.button_type = "warning";
    window.requestAnimationFrame(frame);
  }

  function selectUav(i) {
    M.energy_groups.forEach(function (group, k) { for (const r of group) { r.visible = k === i; } });
    M.energy_fig.title.text = data().energy_titles[i];
    setTime(M.slider.value);
  }

  function onKey(ev) {
    const tag = (ev.composedPath()[0] || {}).tagName || "";
    if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA") { return; }
    const d = data(), step = (d.T_f - d.T0) / 200;
    if (ev.key === " ") { ev.preventDefault(); if (playing) { stop(); } else { play(); } }
    else if (ev.key === "ArrowRight") { M.slider.value = clamp(M.slider.value + step, d.T0, d.T_f); }
    else if (ev.key === "ArrowLeft") { M.slider.value = clamp(M.slider.value - step, d.T0, d.T_f); }
  }

  window.ptrViewer = {
    bind: function (models) {
      if (M !== null) { return; }
      M = models;
      document.addEventListener("keydown", onKey);
      selectUav(M.uav_pick.active);
    },
    setTime: setTime,
    toggle: function () { if (playing) { stop(); } else { play(); } },
    selectUav: function (i) { if (M !== null) { selectUav(i); } },
    jumpTo: function (t) {
      if (M !== null && t !== null && isFinite(t)) { stop(); M.slider.value = clamp(t, data().T0, data().T_f); }
    },
    // For tests and the console: what the page shows now.
    state: function () { return current; },
    playing: function () { return playing; },
    ugvAt: ugvAt,
    planUgvAt: planUgvAt,
    uavAt: function (i, t) { return uavAt(i, t, ugvAt(t)); },
  };
})();
