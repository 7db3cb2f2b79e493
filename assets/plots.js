// The live plots, drawn with uPlot (loaded as the global `uPlot` by index.html): formation
// error with its performance bounds, control force and torque with the saturation limits,
// the observer's disturbance estimate against the true disturbance, and trigger instants.

import { vehicleColor } from './view3d.js';

const MAX_POINTS = 6000; // per series: 5 min of state frames at 20 Hz
const TRIGGER_WINDOW_S = 30;
const CHANNELS = ['x', 'y', 'z', 'φ', 'θ', 'ψ'];
const CHANNEL_COLORS = ['#ff6b6b', '#7ee081', '#6bb8ff', '#ffb86b', '#d58cff', '#5ee0d0'];
const LIMIT_COLOR = '#ff4d4d';
const REDRAW_MS = 250;
// Three series per follower: past a dozen followers the error plot is unreadable and slow.
const MAX_ERROR_FOLLOWERS = 12;

function trim(arrays) {
  if (arrays[0].length <= MAX_POINTS) return;
  // Drop a tenth at once, so trimming is not a shift on every frame.
  const drop = Math.ceil(MAX_POINTS / 10);
  for (const a of arrays) a.splice(0, drop);
}

function axes(label) {
  return [
    { stroke: '#9fb3c8', grid: { stroke: '#1e3247' }, label: 't, s' },
    { stroke: '#9fb3c8', grid: { stroke: '#1e3247' }, label, size: 60 },
  ];
}

function make(el, title, label, series, data) {
  el.replaceChildren();
  return new window.uPlot(
    {
      title,
      width: Math.max(el.clientWidth, 300),
      height: 190,
      scales: { x: { time: false } },
      legend: { live: false },
      cursor: { drag: { x: true, y: false } },
      axes: axes(label),
      series: [{ label: 't' }, ...series],
    },
    data,
    el,
  );
}

function line(label, stroke, extra = {}) {
  return { label, stroke, width: 1.5, points: { show: false }, ...extra };
}

/** All five plots; `reset(hello, tauMax)` rebuilds them for a session's vehicles. */
export class Plots {
  constructor(els) {
    this.els = els;
    this.channel = 0;
    this.obsChannel = 0;
    this.vehicle = null;
    this.dirty = false;
    this.last = 0;
    this.plots = {};
    window.addEventListener('resize', () => this.resize());
  }

  reset(vehicles, tauMax) {
    this.vehicles = vehicles;
    this.tauMax = tauMax;
    this.t = [];
    this.err = new Map(vehicles.map((id) => [id, { e: [], lo: [], hi: [], tau: [], full: [] }]));
    this.triggers = { t: [], y: CHANNELS.map(() => []) };
    this.obs = { t: [], hat: [], truth: [], rows: [] };
    if (!vehicles.includes(this.vehicle)) this.vehicle = vehicles[0] ?? null;
    this.build();
  }

  build() {
    for (const p of Object.values(this.plots)) p.destroy();
    this.plots = {};
    if (!this.vehicles) return;
    const ch = CHANNELS[this.channel];
    const errSeries = [];
    for (const id of this.errorVehicles()) {
      const c = vehicleColor(id);
      errSeries.push(line(`AUV-${id}`, c));
      errSeries.push(line(`${id} lower`, c, { width: 1, dash: [5, 4] }));
      errSeries.push(line(`${id} upper`, c, { width: 1, dash: [5, 4] }));
    }
    const shown = this.errorVehicles().length < this.vehicles.length
      ? ` (AUV-${this.errorVehicles().join(', ')} of ${this.vehicles.length})` : '';
    this.plots.error = make(this.els.error, `formation error z₁ (${ch}) and performance bounds${shown}`, ch, errSeries, this.errorData());
    const v = this.vehicle ?? '-';
    this.plots.force = make(this.els.force, `AUV-${v} control force and saturation`, 'N',
      this.tauSeries(0), this.tauData(0));
    this.plots.torque = make(this.els.torque, `AUV-${v} control torque and saturation`, 'N·m',
      this.tauSeries(3), this.tauData(3));
    const oc = CHANNELS[this.obsChannel];
    this.plots.observer = make(this.els.observer, `AUV-${v} lumped disturbance (${oc}): observer estimate vs true`, oc,
      [line('estimate', '#ffe066'), line('true', '#6bb8ff', { dash: [4, 3] })], this.obsData());
    this.plots.triggers = make(this.els.triggers, 'trigger instants (vehicle, channel)', 'vehicle',
      CHANNELS.map((c, i) => ({
        label: c,
        stroke: CHANNEL_COLORS[i],
        paths: () => null,
        points: { show: true, size: 4, fill: CHANNEL_COLORS[i], stroke: CHANNEL_COLORS[i] },
      })), this.triggerData());
  }

  tauLimits(first) {
    return [...new Set((this.tauMax || []).slice(first, first + 3))];
  }

  tauSeries(first) {
    const names = first === 0 ? ['X (surge)', 'Y (sway)', 'Z (heave)'] : ['K (roll)', 'M (pitch)', 'N (yaw)'];
    const s = names.map((n, i) => line(n, CHANNEL_COLORS[first + i]));
    for (const l of this.tauLimits(first)) {
      s.push(line(`+${l}`, LIMIT_COLOR, { width: 1, dash: [8, 4] }));
      s.push(line(`−${l}`, LIMIT_COLOR, { width: 1, dash: [8, 4] }));
    }
    return s;
  }

  errorVehicles() {
    return this.vehicles.slice(0, MAX_ERROR_FOLLOWERS);
  }

  errorData() {
    const d = [this.t];
    for (const id of this.errorVehicles()) {
      const s = this.err.get(id);
      d.push(s.e, s.lo, s.hi);
    }
    return d;
  }

  tauData(first) {
    const s = this.err.get(this.vehicle);
    const tau = s ? s.tau : [];
    const d = [this.t];
    for (let i = 0; i < 3; i++) d.push(tau.map((row) => (row ? row[first + i] : null)));
    for (const l of this.tauLimits(first)) {
      d.push(this.t.map(() => l), this.t.map(() => -l));
    }
    return d;
  }

  obsData() {
    return [this.obs.t, this.obs.hat, this.obs.truth];
  }

  triggerData() {
    return [this.triggers.t, ...this.triggers.y];
  }

  /** Appends one state frame (every vehicle's error, bounds and force; the triggers). */
  pushState(frame) {
    if (!this.vehicles) return;
    this.t.push(frame.t);
    const seen = new Set();
    for (const v of frame.vehicles) {
      const s = this.err.get(v.vehicle);
      if (!s) continue;
      seen.add(v.vehicle);
      s.e.push(v.z1 ? v.z1[this.channel] : null);
      s.lo.push(v.lower ? v.lower[this.channel] : null);
      s.hi.push(v.upper ? v.upper[this.channel] : null);
      s.tau.push(v.tau_act);
      // The error plot shows one channel; keep all six for a channel switch.
      s.full.push([v.z1, v.lower, v.upper]);
    }
    for (const [id, s] of this.err) {
      if (seen.has(id)) continue;
      s.e.push(null); s.lo.push(null); s.hi.push(null); s.tau.push(null);
      s.full.push([null, null, null]);
    }
    const all = [this.t];
    for (const s of this.err.values()) all.push(s.e, s.lo, s.hi, s.tau, s.full);
    trim(all);
    for (const tr of frame.triggers || []) {
      this.triggers.t.push(tr.t);
      tr.channels.forEach((fired, c) => {
        this.triggers.y[c].push(fired ? tr.vehicle + (c - 2.5) * 0.12 : null);
      });
    }
    const cut = frame.t - TRIGGER_WINDOW_S;
    let drop = 0;
    while (drop < this.triggers.t.length && this.triggers.t[drop] < cut) drop++;
    if (drop > 0) {
      this.triggers.t.splice(0, drop);
      for (const y of this.triggers.y) y.splice(0, drop);
    }
    this.schedule();
  }

  /** Appends telemetry rows (t, dl_hat, dl_true) of the observer plot's vehicle. */
  pushTelemetry(rows) {
    for (const r of rows) {
      if (r.vehicle !== this.vehicle) continue;
      if (this.obs.t.length && r.t <= this.obs.t[this.obs.t.length - 1]) continue;
      this.obs.t.push(r.t);
      this.obs.hat.push(r.dl_hat ? r.dl_hat[this.obsChannel] : null);
      this.obs.truth.push(r.dl_true ? r.dl_true[this.obsChannel] : null);
      this.obs.rows.push([r.dl_hat, r.dl_true]);
    }
    trim([this.obs.t, this.obs.hat, this.obs.truth, this.obs.rows]);
    this.schedule();
  }

  /** The observer plot's latest time, or null: where the next telemetry poll starts. */
  get observerUntil() {
    return this.obs && this.obs.t.length ? this.obs.t[this.obs.t.length - 1] : null;
  }

  setChannel(c) {
    this.channel = c;
    for (const s of this.err?.values() ?? []) {
      s.e = s.full.map((f) => (f[0] ? f[0][c] : null));
      s.lo = s.full.map((f) => (f[1] ? f[1][c] : null));
      s.hi = s.full.map((f) => (f[2] ? f[2][c] : null));
    }
    this.build();
  }

  setObserverChannel(c) {
    this.obsChannel = c;
    if (this.obs) {
      const rows = this.obs.rows;
      this.obs.hat = rows.map((r) => (r[0] ? r[0][c] : null));
      this.obs.truth = rows.map((r) => (r[1] ? r[1][c] : null));
    }
    this.build();
  }

  /** A new vehicle for the force and observer plots; the observer history restarts. */
  setVehicle(id) {
    this.vehicle = id;
    this.obs = { t: [], hat: [], truth: [], rows: [] };
    this.build();
  }

  schedule() {
    this.dirty = true;
    if (this.pending) return;
    this.pending = true;
    const wait = Math.max(0, REDRAW_MS - (performance.now() - this.last));
    setTimeout(() => requestAnimationFrame(() => this.redraw()), wait);
  }

  redraw() {
    this.pending = false;
    if (!this.dirty || !this.plots.error) return;
    this.dirty = false;
    this.last = performance.now();
    this.plots.error.setData(this.errorData());
    this.plots.force.setData(this.tauData(0));
    this.plots.torque.setData(this.tauData(3));
    this.plots.observer.setData(this.obsData());
    this.plots.triggers.setData(this.triggerData());
  }

  resize() {
    for (const [name, p] of Object.entries(this.plots)) {
      p.setSize({ width: Math.max(this.els[name].clientWidth, 300), height: 190 });
    }
  }
}
