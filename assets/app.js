// The dashboard: session creation and control over REST, the live view over the session
// stream (api/websocket.md); the Sweeps view is sweeps.js. `window.__auvswarm` mirrors what the page shows, so tests and
// people at the console can read it without scraping the DOM.

import { ApiError, request, streamUrl } from './api.js';
import { LINK_COLORS, LINK_FAIR_RATIO, LINK_GOOD_RATIO, createView, linkQuality, vehicleColor } from './view3d.js';
import { Plots } from './plots.js';
import { initSweeps } from './sweeps.js';

const $ = (id) => document.getElementById(id);
const RATE_HZ = 20;
const TELEMETRY_POLL_MS = 1000;
const TELEMETRY_ROWS_PER_POLL = 300;
const MAX_RECONNECTS = 10;
// The stream's state frames carry no channel state; an acoustic session's links come from
// the state route at this period.
const COMMS_POLL_MS = 500;

const S = {
  session: null, // the session as the API last described it
  connected: false,
  vehicles: [], // every follower of the session
  t: 0,
  step: 0,
  frames: 0, // state frames received
  tree: {}, // follower id -> parent (0 = leader; null = out of the tree)
  treeChanges: 0, // times the tree differed from the previous frame's
  events: [], // the session's log, in order
  lastError: null, // { code, message } of the last error shown
  view: 'none',
  acoustic: false, // the session runs over the acoustic channel
  comms: null, // its latest channel state: { in_flight, links: [{ a, b, up, age_s, delivery_ratio }] }
};
window.__auvswarm = S;

let socket = null;
let reconnects = 0;
let tauMax = [];
let ts = 0.01;
let telemetryBusy = false;
let fleetTimer = null;
let latestFrame = null;
let commsBusy = false;

const view = createView($('view3d'));
S.view = view.kind;
const plots = new Plots({
  error: $('plot-error'),
  force: $('plot-force'),
  torque: $('plot-torque'),
  observer: $('plot-observer'),
  triggers: $('plot-triggers'),
});

// ---------------------------------------------------------------- errors

function showError(e) {
  const code = e instanceof ApiError ? e.code : 'client_error';
  const message = e.message || String(e);
  S.lastError = { code, message };
  const box = $('error');
  box.replaceChildren();
  const c = document.createElement('b');
  c.textContent = `${code}:`;
  const m = document.createElement('span');
  m.textContent = message;
  box.append(c, m);
  const close = document.createElement('button');
  close.type = 'button';
  close.textContent = '×';
  close.title = 'dismiss';
  close.onclick = () => { box.hidden = true; };
  box.append(close);
  box.hidden = false;
}

function clearError() {
  $('error').hidden = true;
}

// Runs an async UI action; any failure lands in the error banner.
function guarded(fn) {
  return async (...args) => {
    try {
      await fn(...args);
    } catch (e) {
      showError(e);
    }
  };
}

// ---------------------------------------------------------------- status

function setSession(session) {
  S.session = session;
  const st = $('status');
  st.dataset.state = session.state;
  const mode = session.mode.kind === 'fast' ? 'fast' : `realtime ×${session.mode.speed}`;
  const achieved = session.realtime_factor == null ? '' : ` (achieved ×${session.realtime_factor.toFixed(1)})`;
  const dur = session.total_steps * ts;
  st.textContent = `${session.scenario} · ${session.state} · t = ${S.t.toFixed(2)} s / ${dur.toFixed(0)} s · ${mode}${achieved}`;
  if (session.controller) st.textContent += ` · ${controllerText(session.controller)}`;
  if (S.comms) st.textContent += ` · ${commsText(S.comms)}`;
  if (session.failure_reason) st.textContent += ` · failed: ${session.failure_reason}`;
}

// Sessions whose followers take their commands from a client (api/controller.md).
function controllerText(c) {
  if (c.source === 'replay') return 'external controller, replayed';
  const now = c.connected ? (c.waiting ? 'connected, waiting' : 'connected') : (c.waiting ? 'waiting for a client' : 'no client');
  return `external controller (${now}; ${c.commands} commands, ${c.timeouts} timeouts)`;
}

function commsText(c) {
  const up = c.links.filter((l) => l.up).length;
  return `links ${up} / ${c.links.length} up · ${c.in_flight} in flight`;
}

function setConnected(on, text) {
  S.connected = on;
  const c = $('conn');
  c.className = `conn ${on ? 'on' : 'off'}`;
  c.textContent = `stream: ${text}`;
}

// ---------------------------------------------------------------- presets, creation

async function loadPresets() {
  const { presets } = await request('GET', '/v1/presets');
  const sel = $('preset');
  sel.replaceChildren(...presets.map((p) => {
    const o = document.createElement('option');
    o.value = p.name;
    o.textContent = p.name;
    o.title = p.description;
    return o;
  }));
  if (presets.some((p) => p.name === 'paper')) sel.value = 'paper';
}

async function loadSessions() {
  const { sessions } = await request('GET', '/v1/sessions');
  const sel = $('sessions');
  const first = sel.options[0];
  sel.replaceChildren(first, ...sessions.map((s) => {
    const o = document.createElement('option');
    o.value = s.id;
    o.textContent = `${s.scenario} · ${s.state} · ${s.id.slice(0, 8)}${s.controller ? ' · external' : ''}`;
    return o;
  }));
}

function createBody() {
  const text = $('scenario').value.trim();
  let body;
  if (text && $('scenario-box').open) {
    let parsed;
    try {
      parsed = JSON.parse(text);
    } catch (e) {
      throw new ApiError(0, 'malformed_json', `the pasted scenario is not JSON: ${e.message}`);
    }
    const isRequest = parsed && typeof parsed === 'object'
      && ('scenario' in parsed || 'preset' in parsed || 'replay' in parsed);
    body = isRequest ? { ...parsed } : { scenario: parsed };
  } else {
    body = { preset: $('preset').value };
  }
  if (!('mode' in body)) {
    const fast = document.querySelector('input[name=mode]:checked').value === 'fast';
    body.mode = fast ? { kind: 'fast' } : { kind: 'realtime', speed: Number($('create-speed').value) };
  }
  if (!('autostart' in body)) body.autostart = $('autostart').checked;
  return body;
}

const create = guarded(async () => {
  const { session } = await request('POST', '/v1/sessions', createBody());
  clearError();
  await attach(session);
  loadSessions().catch(showError);
});

const attachSelected = guarded(async () => {
  const id = $('sessions').value;
  if (!id) return;
  const { session } = await request('GET', `/v1/sessions/${id}`);
  clearError();
  await attach(session);
});

const loadPresetScenario = guarded(async () => {
  const body = await request('GET', `/v1/presets/${encodeURIComponent($('preset').value)}`);
  $('scenario').value = JSON.stringify(body, null, 2);
});

// ---------------------------------------------------------------- attaching a session

async function attach(session) {
  if (socket) {
    socket.onclose = null;
    socket.close(1000);
    socket = null;
  }
  Object.assign(S, { session, t: session.t, step: session.step, frames: 0, tree: {}, treeChanges: 0, events: [], comms: null });
  const { replay } = await request('GET', `/v1/sessions/${session.id}/export`);
  tauMax = replay.scenario.tau_max || [];
  ts = replay.scenario.ts_s || 0.01;
  // An ideal scenario leaves `comms` out.
  S.acoustic = !!replay.scenario.comms && replay.scenario.comms.model !== 'ideal';
  $('link-legend').hidden = !S.acoustic;
  view.reset();
  renderLog();
  renderTree();
  setSession(session);
  reconnects = 0;
  connect(session.id);
  if (S.acoustic) pollComms();
}

function connect(id) {
  setConnected(false, 'connecting');
  const ws = new WebSocket(streamUrl(id, RATE_HZ));
  socket = ws;
  ws.onmessage = (m) => {
    let frame;
    try {
      frame = JSON.parse(m.data);
    } catch {
      return;
    }
    onFrame(frame);
  };
  ws.onopen = () => setConnected(true, 'open');
  ws.onclose = (ev) => {
    if (socket !== ws) return;
    setConnected(false, `closed (${ev.code}${ev.reason ? ': ' + ev.reason : ''})`);
    // 1000: the session was deleted. A finished session sends nothing more worth waiting for.
    const over = ev.code === 1000 || (S.session && ['finished', 'failed'].includes(S.session.state));
    if (!over && reconnects < MAX_RECONNECTS) {
      reconnects += 1;
      setTimeout(() => { if (socket === ws) connect(id); }, 1000 * reconnects);
    } else if (!over) {
      showError(new ApiError(0, 'stream_closed', `the stream closed (${ev.code}) and did not reopen`));
    }
  };
}

function onFrame(f) {
  switch (f.type) {
    case 'hello':
      onHello(f);
      break;
    case 'state':
      onState(f);
      break;
    case 'event':
      addEvents([f]);
      break;
    case 'status':
      setSession(f.session);
      if (['finished', 'failed'].includes(f.session.state)) {
        pollTelemetry();
        pollComms();
      }
      break;
    case 'lagged':
      addNote(`lagged: ${f.skipped} ${f.source} skipped`);
      break;
    case 'error':
      showError(new ApiError(0, f.error.code, f.error.message));
      break;
    default:
      break;
  }
}

function onHello(h) {
  reconnects = 0;
  S.vehicles = h.all_vehicles;
  setSession(h.session);
  for (const id of ['vehicle', 'plot-vehicle']) {
    const sel = $(id);
    const keep = Number(sel.value);
    sel.replaceChildren(...h.all_vehicles.map((v) => {
      const o = document.createElement('option');
      o.value = String(v);
      o.textContent = `AUV-${v}`;
      return o;
    }));
    if (h.all_vehicles.includes(keep)) sel.value = String(keep);
  }
  plots.reset(h.all_vehicles, tauMax);
  plots.setVehicle(Number($('plot-vehicle').value));
  if (['finished', 'failed'].includes(h.session.state)) pollTelemetry();
  // Entries logged before this connection; those that also arrive on the stream are merged.
  request('GET', `/v1/sessions/${h.session.id}/events`)
    .then((r) => addEvents(r.events))
    .catch(showError);
}

function onState(f) {
  S.t = f.t;
  S.step = f.step;
  S.frames += 1;
  if (f.step > 0) ts = f.t / f.step;
  view.update(f);
  plots.pushState(f);
  const tree = {};
  for (const v of f.vehicles) tree[v.vehicle] = v.parent;
  if (JSON.stringify(tree) !== JSON.stringify(S.tree)) {
    if (S.frames > 1) S.treeChanges += 1;
    S.tree = tree;
    renderTree(f.vehicles);
  }
  // The table and the status line at most 4 times a second, the latest frame always last.
  latestFrame = f;
  if (!fleetTimer) {
    fleetTimer = setTimeout(() => {
      fleetTimer = null;
      renderFleet(latestFrame.vehicles);
      if (S.session) setSession({ ...S.session, t: latestFrame.t, step: latestFrame.step });
    }, 250);
  }
}

// ---------------------------------------------------------------- tree and fleet

function renderTree(vehicles = []) {
  const pre = $('tree');
  pre.dataset.tree = JSON.stringify(S.tree);
  const children = new Map();
  for (const [id, parent] of Object.entries(S.tree)) {
    if (parent === null) continue;
    if (!children.has(parent)) children.set(parent, []);
    children.get(parent).push(Number(id));
  }
  const lines = ['leader'];
  const walk = (node, prefix, depth) => {
    const kids = (children.get(node) || []).sort((a, b) => a - b);
    kids.forEach((k, i) => {
      const last = i === kids.length - 1;
      lines.push(`${prefix}${last ? '└─ ' : '├─ '}AUV-${k}`);
      if (depth < 64) walk(k, prefix + (last ? '   ' : '│  '), depth + 1);
    });
  };
  walk(0, '', 0);
  const out = Object.entries(S.tree).filter(([, p]) => p === null).map(([id]) => `AUV-${id}`);
  const lost = vehicles.filter((v) => !v.comm).map((v) => `AUV-${v.vehicle}`);
  if (out.length) lines.push('', `out of the tree: ${out.join(', ')}`);
  if (lost.length) lines.push(`no communication: ${lost.join(', ')}`);
  pre.textContent = Object.keys(S.tree).length ? lines.join('\n') : '(no state yet)';
}

function renderFleet(vehicles) {
  const table = $('fleet');
  const head = '<tr><th></th><th>AUV</th><th>parent</th><th>comm</th><th>fault</th><th>max |z₁|/bound</th></tr>';
  const rows = vehicles.map((v) => {
    let ratio = '–';
    if (v.z1 && v.upper) {
      ratio = Math.max(...v.z1.map((e, i) => Math.abs(e) / Math.max(v.upper[i], 1e-12))).toFixed(2);
    }
    const parent = v.parent === null ? '–' : v.parent === 0 ? 'leader' : `AUV-${v.parent}`;
    return `<tr data-vehicle="${v.vehicle}" class="${v.comm ? '' : 'lost'}">`
      + `<td><span class="swatch" style="background:${vehicleColor(v.vehicle)}"></span></td>`
      + `<td>${v.vehicle}</td><td>${parent}</td><td>${v.comm ? 'ok' : 'lost'}</td>`
      + `<td>${v.faulted ? 'yes' : ''}</td><td>${ratio}</td></tr>`;
  });
  table.innerHTML = head + rows.join('');
}

// ---------------------------------------------------------------- event log

const entryKey = (e) => `${e.step}|${JSON.stringify(e.event ?? e.reconfiguration ?? e)}`;
const slotName = (i) => (i < 20 ? String.fromCharCode(0x2460 + i) : `#${i + 1}`);

function addEvents(entries) {
  const known = new Set(S.events.map(entryKey));
  let added = false;
  for (const e of entries) {
    const k = entryKey(e);
    if (known.has(k)) continue;
    known.add(k);
    // Strip the frame's `type`: entries read the same from the stream and from REST.
    const { type: _type, ...entry } = e;
    S.events.push(entry);
    added = true;
  }
  if (!added) return;
  S.events.sort((a, b) => a.step - b.step);
  renderLog();
}

function addNote(text) {
  const li = document.createElement('li');
  li.className = 'note';
  li.textContent = text;
  $('events').prepend(li);
}

function describeTree(parent) {
  return Object.entries(parent)
    .map(([child, p]) => [Number(child), p])
    .sort((a, b) => a[1] - b[1] || a[0] - b[0])
    .map(([child, p]) => `${p}→${child}`)
    .join(', ');
}

function describe(e) {
  if (e.event) {
    const ev = e.event;
    let what = ev.kind;
    if (ev.vehicle !== undefined) what += ` AUV-${ev.vehicle}`;
    if (ev.kind === 'formation_change') what += ` (${ev.slots.length} slots)`;
    if (ev.kind === 'actuator_fault') what += ` health [${ev.health.join(', ')}]`;
    return what;
  }
  const r = e.reconfiguration;
  let what = `reconfiguration (${r.cause}${r.vehicle !== undefined ? ` AUV-${r.vehicle}` : ''}): tree ${describeTree(r.parent)}, cost ${r.tree_cost.toFixed(2)}`;
  if (r.assignment) {
    const a = Object.entries(r.assignment).map(([v, slot]) => `AUV-${v}→${slotName(slot)}`).join(', ');
    what += `; assignment ${a}, cost ${r.assignment_cost.toFixed(2)}`;
  }
  return what;
}

function renderLog() {
  const ol = $('events');
  ol.replaceChildren(...S.events.slice().reverse().map((e) => {
    const li = document.createElement('li');
    li.dataset.testid = 'event-entry';
    li.dataset.kind = e.event ? e.event.kind : 'reconfiguration';
    li.className = e.event ? 'event' : 'reconf';
    const t = document.createElement('span');
    t.className = 't';
    t.textContent = `${e.t.toFixed(2)} s`;
    const src = document.createElement('span');
    src.className = 'src';
    // A reconfiguration is the automatic answer to its cause, which carries the origin.
    src.textContent = e.reconfiguration ? '' : e.injected ? 'injected' : 'scheduled';
    li.append(t, ' ', describe(e), ' ', src);
    return li;
  }));
  ol.dataset.count = String(S.events.length);
}

// ---------------------------------------------------------------- control and inject

function requireSession() {
  if (!S.session) throw new ApiError(0, 'no_session', 'create or attach a session first');
  return S.session.id;
}

const control = guarded(async (action) => {
  const id = requireSession();
  const body = { action };
  if (action === 'step') body.steps = Math.max(1, Math.round(Number($('steps').value)));
  if (action === 'speed') body.speed = Number($('speed').value);
  const { session } = await request('POST', `/v1/sessions/${id}/control`, body);
  setSession(session);
});

function numbers(text, what) {
  let v;
  try {
    v = JSON.parse(text.trim().startsWith('[') ? text : `[${text}]`);
  } catch (e) {
    throw new ApiError(0, 'invalid_input', `${what}: ${e.message}`);
  }
  return v;
}

const inject = guarded(async (kind) => {
  const id = requireSession();
  const vehicle = Number($('vehicle').value);
  let event;
  if (kind === 'formation_change') {
    event = { kind, slots: numbers($('slots').value, 'slots') };
  } else if (kind === 'actuator_fault') {
    event = { kind, vehicle, health: numbers($('fault-health').value, 'fault health') };
  } else {
    event = { kind, vehicle };
  }
  const r = await request('POST', `/v1/sessions/${id}/events`, event);
  clearError();
  if (r && Array.isArray(r.entries)) addEvents(r.entries);
});

// ---------------------------------------------------------------- observer telemetry

// The stream carries no observer signals; the plot reads them from the telemetry route,
// decimated so one poll stays small whatever the speed.
async function pollTelemetry() {
  const s = S.session;
  const v = plots.vehicle;
  if (!s || v === null || telemetryBusy) return;
  const from = plots.observerUntil ?? Math.max(0, S.t - 60);
  if (S.t <= from) return;
  const every = Math.max(1, Math.ceil((S.t - from) / ts / TELEMETRY_ROWS_PER_POLL));
  telemetryBusy = true;
  try {
    const q = new URLSearchParams({ from: String(from), vehicles: String(v), every: String(every) });
    const r = await request('GET', `/v1/sessions/${s.id}/telemetry?${q}`);
    if (S.session && S.session.id === s.id && plots.vehicle === v) plots.pushTelemetry(r.telemetry);
  } catch (e) {
    if (!(e instanceof ApiError && e.code === 'session_not_found')) showError(e);
  } finally {
    telemetryBusy = false;
  }
}

// ---------------------------------------------------------------- channel state

async function pollComms() {
  const s = S.session;
  if (!s || !S.acoustic || commsBusy) return;
  commsBusy = true;
  try {
    const { state } = await request('GET', `/v1/sessions/${s.id}/state`);
    if (!S.session || S.session.id !== s.id || !state.comms) return;
    S.comms = state.comms;
    view.setLinks(state.comms.links);
    renderLinks(state.comms);
  } catch (e) {
    if (!(e instanceof ApiError && e.code === 'session_not_found')) showError(e);
  } finally {
    commsBusy = false;
  }
}

function renderLinks(c) {
  const counts = { good: 0, fair: 0, poor: 0, down: 0 };
  for (const l of c.links) counts[linkQuality(l)] += 1;
  const legend = $('link-legend');
  legend.dataset.counts = JSON.stringify(counts);
  for (const [q, n] of Object.entries(counts)) legend.querySelector(`[data-quality=${q}] .n`).textContent = String(n);
}

function initLegend() {
  const legend = $('link-legend');
  const pct = (r) => `${Math.round(r * 100)}%`;
  const bands = {
    good: `≥ ${pct(LINK_GOOD_RATIO)}`,
    fair: `≥ ${pct(LINK_FAIR_RATIO)}`,
    poor: `< ${pct(LINK_FAIR_RATIO)}`,
    down: 'down',
  };
  legend.replaceChildren('links (delivery ratio): ', ...Object.entries(bands).map(([q, text]) => {
    const item = document.createElement('span');
    item.dataset.quality = q;
    item.className = `link ${q}`;
    const mark = document.createElement('span');
    mark.className = 'mark';
    mark.style.borderColor = LINK_COLORS[q];
    const n = document.createElement('span');
    n.className = 'n';
    item.append(mark, ` ${text} (`, n, ') ');
    return item;
  }));
}

// ---------------------------------------------------------------- wiring

$('create').onclick = create;
$('attach').onclick = attachSelected;
$('fit').onclick = () => view.fit();
$('load-preset').onclick = loadPresetScenario;
$('sessions').onfocus = () => loadSessions().catch(showError);
for (const b of document.querySelectorAll('[data-action]')) b.onclick = () => control(b.dataset.action);
for (const b of document.querySelectorAll('[data-inject]')) b.onclick = () => inject(b.dataset.inject);
$('channel').onchange = (e) => plots.setChannel(Number(e.target.value));
$('obs-channel').onchange = (e) => plots.setObserverChannel(Number(e.target.value));
$('plot-vehicle').onchange = (e) => plots.setVehicle(Number(e.target.value));
setInterval(() => {
  if (S.session && S.session.state !== 'finished') pollTelemetry();
}, TELEMETRY_POLL_MS);
setInterval(() => {
  if (S.acoustic && S.session && !['finished', 'failed'].includes(S.session.state)) pollComms();
}, COMMS_POLL_MS);

initLegend();
renderTree();
initSweeps(showError);
Promise.all([loadPresets(), loadSessions()])
  .then(() => { document.body.dataset.ready = 'true'; })
  .catch(showError);
