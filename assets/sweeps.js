// The Sweeps view: the server's sweeps with their state and progress (polled), a new sweep
// from a shipped study or a pasted spec, cancel, and for the selected sweep its report's
// success table, its paired comparisons and its figures inline (api/sweeps/README.md).
// `window.__auvswarm.sweeps` mirrors what the view shows.

import { request, requestText } from './api.js';

const $ = (id) => document.getElementById(id);
const LIST_POLL_MS = 1000;
// Figures of a running sweep are redrawn on the server per request: not more often than this.
const FIGURE_REFRESH_MS = 4000;
// The studies shipped in api/sweeps/, served beside the dashboard's assets.
const STUDIES = ['small', 'paper-seeds', 'integration', 'stress'];

const V = {
  list: [], // every sweep, as GET /v1/sweeps last described them
  selected: null, // id of the sweep shown in detail
  report: null, // its report.json, as last fetched
  reportDone: -1, // the runs done when that report was fetched
  figures: [], // names of the figures shown
  figuresDone: -1, // the runs done when they were fetched
  figuresAt: 0, // when they arrived, ms
  figuresCost: 0, // how long they took, ms
  polls: 0,
};

function cell(row, text, cls) {
  const td = document.createElement('td');
  td.textContent = text;
  if (cls) td.className = cls;
  row.append(td);
  return td;
}

function headRow(table, names) {
  const tr = document.createElement('tr');
  for (const n of names) {
    const th = document.createElement('th');
    th.textContent = n;
    tr.append(th);
  }
  table.append(tr);
}

const fixed = (x, d) => (x == null || !Number.isFinite(x) ? '—' : x.toFixed(d));
const interval = (ci, d) => (ci ? `[${fixed(ci[0], d)}, ${fixed(ci[1], d)}]` : '');
const params = (p) => Object.entries(p || {}).map(([k, v]) => `${k} = ${JSON.stringify(v)}`).join(', ') || '—';
const finished = (s) => !['queued', 'running'].includes(s.state);

function eta(s) {
  if (s.eta_s == null) return finished(s) ? `${s.elapsed_s.toFixed(0)} s` : '—';
  return `${Math.ceil(s.eta_s)} s left`;
}

function renderList(showError) {
  const table = $('sweep-list');
  table.replaceChildren();
  headRow(table, ['sweep', 'state', 'progress', 'done / failed / total', 'ETA', '']);
  for (const s of V.list) {
    const tr = document.createElement('tr');
    tr.dataset.testid = 'sweep-row';
    tr.dataset.id = s.id;
    tr.dataset.state = s.state;
    if (s.id === V.selected) tr.className = 'selected';
    cell(tr, s.name || s.id.slice(0, 8)).title = s.id;
    cell(tr, s.state, `state-${s.state}`);
    const bar = document.createElement('progress');
    bar.max = Math.max(1, s.runs.total);
    bar.value = s.runs.done;
    cell(tr, '').append(bar);
    cell(tr, `${s.runs.done} / ${s.runs.failed} / ${s.runs.total}`).dataset.testid = 'sweep-progress';
    cell(tr, eta(s));
    const actions = cell(tr, '');
    const show = document.createElement('button');
    show.type = 'button';
    show.textContent = 'show';
    show.dataset.testid = 'sweep-show';
    show.onclick = () => select(s.id, showError);
    actions.append(show);
    if (!finished(s)) {
      const cancel = document.createElement('button');
      cancel.type = 'button';
      cancel.textContent = 'cancel';
      cancel.dataset.testid = 'sweep-cancel';
      cancel.onclick = () => cancelSweep(s.id).catch(showError);
      actions.append(cancel);
    }
    table.append(tr);
  }
}

function renderReport(report) {
  const groups = $('sweep-groups');
  groups.replaceChildren();
  headRow(groups, ['controller', 'parameters', 'runs', 'success rate [95 % Wilson]', 'median settling s [95 % CI]']);
  for (const g of report.groups) {
    const tr = document.createElement('tr');
    tr.dataset.testid = 'sweep-group';
    cell(tr, g.controller);
    cell(tr, params(g.parameters));
    cell(tr, String(g.runs));
    cell(tr, `${fixed(g.success_rate, 3)} ${interval(g.success_ci95, 3)}`);
    const st = g.metrics.settling_time_s;
    cell(tr, st ? `${fixed(st.p50, 2)} ${interval(st.median_ci95, 2)} (n = ${st.n})` : 'none settled');
    groups.append(tr);
  }
  const comps = $('sweep-comparisons');
  comps.replaceChildren();
  headRow(comps, ['A vs B', 'parameters', 'seeds', 'both settled', 'A faster', 'median A − B s [95 % CI]', 'only A held', 'only B held']);
  for (const c of report.comparisons) {
    const tr = document.createElement('tr');
    tr.dataset.testid = 'sweep-comparison';
    cell(tr, `${c.a} vs ${c.b}`);
    cell(tr, params(c.parameters));
    cell(tr, String(c.seeds));
    cell(tr, String(c.both_settled));
    cell(tr, c.fraction_a_faster == null ? '—' : `${(c.fraction_a_faster * 100).toFixed(1)} %`);
    cell(tr, c.median_difference_s == null ? '—' : `${fixed(c.median_difference_s, 3)} ${interval(c.median_difference_ci95, 3)}`);
    cell(tr, String(c.only_a_held));
    cell(tr, String(c.only_b_held));
    comps.append(tr);
  }
}

async function loadFigures(id) {
  const { figures } = await request('GET', `/v1/sweeps/${encodeURIComponent(id)}/figures`);
  const shown = [];
  const boxes = [];
  for (const f of figures) {
    const text = await requestText(f.url);
    const doc = new DOMParser().parseFromString(text, 'image/svg+xml');
    if (doc.querySelector('parsererror')) throw new Error(`figure ${f.name} is not valid SVG`);
    const fig = document.createElement('figure');
    fig.dataset.testid = 'sweep-figure';
    fig.dataset.name = f.name;
    const cap = document.createElement('figcaption');
    cap.textContent = `${f.name}: ${f.title}`;
    fig.append(cap, document.importNode(doc.documentElement, true));
    boxes.push(fig);
    shown.push(f.name);
  }
  if (V.selected !== id) return;
  $('sweep-figures').replaceChildren(...boxes);
  V.figures = shown;
}

// Brings the detail of the selected sweep up to its runs done: the report on every change,
// the figures at most every FIGURE_REFRESH_MS while running and once more when it ends.
let detailBusy = false;

async function refreshDetail(showError) {
  if (detailBusy) return;
  detailBusy = true;
  try {
    await refreshSelected(showError);
  } finally {
    detailBusy = false;
  }
}

async function refreshSelected(showError) {
  const id = V.selected;
  const s = V.list.find((x) => x.id === id);
  if (!s) return;
  $('sweep-title').textContent = `${s.name || s.id} · ${s.state} · ${s.runs.done} of ${s.runs.total} runs`;
  try {
    if (V.reportDone !== s.runs.done) {
      const report = await request('GET', `/v1/sweeps/${encodeURIComponent(id)}/report`);
      if (V.selected !== id) return;
      V.report = report;
      V.reportDone = s.runs.done;
      renderReport(report);
    }
    // A large sweep's figures take seconds to draw: wait four times as long as the last
    // drawing took, so the view never keeps the server's solve pool busy.
    const pause = Math.max(FIGURE_REFRESH_MS, 4 * V.figuresCost);
    const due = Date.now() - V.figuresAt >= pause || finished(s);
    if (V.figuresDone !== s.runs.done && due) {
      const started = Date.now();
      await loadFigures(id);
      V.figuresAt = Date.now();
      V.figuresCost = V.figuresAt - started;
      V.figuresDone = s.runs.done;
    }
  } catch (e) {
    showError(e);
  }
}

async function select(id, showError) {
  V.selected = id;
  V.report = null;
  V.reportDone = -1;
  V.figures = [];
  V.figuresDone = -1;
  V.figuresAt = 0;
  V.figuresCost = 0;
  $('sweep-detail').hidden = false;
  $('sweep-groups').replaceChildren();
  $('sweep-comparisons').replaceChildren();
  $('sweep-figures').replaceChildren();
  renderList(showError);
  // A refresh of the sweep shown before may be under way: wait for it, then start afresh.
  for (let k = 0; k < 100 && detailBusy; k += 1) await new Promise((r) => setTimeout(r, 50));
  await refreshDetail(showError);
}

async function cancelSweep(id) {
  await request('DELETE', `/v1/sweeps/${encodeURIComponent(id)}`);
  await poll();
}

let pollBusy = false;
let onPolled = () => {};

async function poll() {
  if (pollBusy) return;
  pollBusy = true;
  try {
    const { sweeps } = await request('GET', '/v1/sweeps');
    V.list = sweeps;
    V.polls += 1;
    onPolled();
  } finally {
    pollBusy = false;
  }
}

async function loadStudy() {
  const name = $('study').value;
  return request('GET', `/assets/${name}.json`);
}

/** Wires the view; `showError` shows a failure in the page's banner. */
export function initSweeps(showError) {
  window.__auvswarm.sweeps = V;
  const study = $('study');
  study.replaceChildren(...STUDIES.map((n) => {
    const o = document.createElement('option');
    o.value = n;
    o.textContent = n;
    return o;
  }));
  $('study-load').onclick = async () => {
    try {
      $('sweep-spec').value = JSON.stringify(await loadStudy(), null, 2);
    } catch (e) {
      showError(e);
    }
  };
  $('sweep-create').onclick = async () => {
    try {
      const text = $('sweep-spec').value.trim();
      let spec;
      if (text) {
        try {
          spec = JSON.parse(text);
        } catch (e) {
          throw new Error(`the sweep spec is not JSON: ${e.message}`);
        }
      } else {
        spec = await loadStudy();
      }
      const { sweep } = await request('POST', '/v1/sweeps', spec);
      await poll();
      await select(sweep.id, showError);
    } catch (e) {
      showError(e);
    }
  };
  onPolled = () => {
    renderList(showError);
    if (V.selected) refreshDetail(showError);
  };
  const tabs = { session: $('tab-session'), sweeps: $('tab-sweeps') };
  const views = { session: $('session-view'), sweeps: $('sweeps-view') };
  for (const [name, tab] of Object.entries(tabs)) {
    tab.onclick = () => {
      for (const [other, view] of Object.entries(views)) {
        view.hidden = other !== name;
        tabs[other].classList.toggle('on', other === name);
      }
      if (name === 'sweeps') poll().catch(showError);
    };
  }
  setInterval(() => {
    if (!views.sweeps.hidden) poll().catch(showError);
  }, LIST_POLL_MS);
}
