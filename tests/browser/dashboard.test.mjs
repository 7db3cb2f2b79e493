// Browser test of the dashboard: a real auvswarm server on a free loopback port (with a
// token, so the page's `?token=` path is exercised), headless Chromium driven by
// playwright-core. The page creates the paper session at 20x real time, waits for its
// scheduled 20 s reconfiguration, then a click on "Comm loss" must change the tree view
// and the event log; the same scenario over the acoustic channel shows the link legend and
// the channel's figures, which the ideal one does not. Then the Sweeps view: the shipped `small` study, cut to eight 3 s runs,
// started from the view, must show its progress, its report's success table and comparisons
// and its figures inline; a long sweep started there must cancel from its row. Leaves
// screenshots in target/browser/dashboard.png and sweeps.png.
//
//   node dashboard.test.mjs            (AUVSWARM_BIN overrides the binary)

import { spawn } from 'node:child_process';
import { randomBytes } from 'node:crypto';
import { existsSync, mkdirSync, mkdtempSync, rmSync, statSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

import { chromium } from 'playwright-core';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
const SCREENSHOT = join(ROOT, 'target', 'browser', 'dashboard.png');
const SWEEPS_SCREENSHOT = join(ROOT, 'target', 'browser', 'sweeps.png');
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const CHROMIUM_FLAGS = [
  '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
];
const OVERALL_MS = 300_000;
// The 20 s reconfiguration arrives after ~1 s of wall time on an idle machine; the waits
// below leave room for a loaded one, where a debug build falls behind real time.
const SPEED = 20;

function log(...args) {
  console.log('[browser-test]', ...args);
}

// The newer of the release and debug builds: a stale one must not hide a fresh one.
function binary() {
  if (process.env.AUVSWARM_BIN) return process.env.AUVSWARM_BIN;
  const found = ['release', 'debug']
    .map((p) => join(ROOT, 'target', p, 'auvswarm'))
    .filter((p) => existsSync(p))
    .sort((a, b) => statSync(b).mtimeMs - statSync(a).mtimeMs);
  if (!found.length) throw new Error('no auvswarm binary: run `cargo build --release --bin auvswarm` first');
  return found[0];
}

function freePort() {
  return new Promise((ok, fail) => {
    const srv = createServer();
    srv.once('error', fail);
    srv.listen(0, '127.0.0.1', () => {
      const { port } = srv.address();
      srv.close(() => ok(port));
    });
  });
}

// The server of the current run, so the watchdog can end it too.
let running = null;

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function waitFor(what, timeoutMs, probe) {
  const until = Date.now() + timeoutMs;
  let last;
  while (Date.now() < until) {
    try {
      last = await probe();
      if (last) return last;
    } catch (e) {
      last = e;
    }
    await sleep(100);
  }
  throw new Error(`timed out after ${timeoutMs} ms waiting for ${what} (last: ${last instanceof Error ? last.message : JSON.stringify(last)})`);
}

function startServer(bin, port, token) {
  const out = [];
  const child = spawn(bin, ['serve', '--ephemeral', '--addr', `127.0.0.1:${port}`], {
    env: { ...process.env, AUVSWARM_TOKEN: token, RUST_LOG: 'info', AUVSWARM_LOG_FORMAT: 'text' },
    stdio: ['ignore', 'pipe', 'pipe'],
  });
  child.stdout.on('data', (d) => out.push(d.toString()));
  child.stderr.on('data', (d) => out.push(d.toString()));
  child.on('error', (e) => out.push(`cannot start ${bin}: ${e.message}\n`));
  return { child, output: () => out.join('') };
}

async function stopServer(server) {
  if (server.child.exitCode !== null || server.child.signalCode !== null) return;
  const exited = new Promise((r) => server.child.once('exit', r));
  server.child.kill('SIGTERM');
  const gone = await Promise.race([exited.then(() => true), sleep(10_000).then(() => false)]);
  if (!gone) {
    server.child.kill('SIGKILL');
    await Promise.race([exited, sleep(5_000)]);
  }
}

async function main() {
  const bin = binary();
  const port = await freePort();
  const token = randomBytes(12).toString('hex');
  const base = `http://127.0.0.1:${port}`;
  log('server', bin, 'on', base);
  const server = startServer(bin, port, token);
  running = server;
  const profile = mkdtempSync(join(tmpdir(), 'auvswarm-chromium-'));
  let context;
  const pageErrors = [];
  try {
    await waitFor('the server to answer /healthz', 30_000, async () => (await fetch(`${base}/healthz`)).ok);
    if (!server.output().includes(`auvswarm serving on ${base}/ (dashboard)`)) {
      throw new Error(`the server did not log the dashboard URL:\n${server.output()}`);
    }

    context = await chromium.launchPersistentContext(profile, {
      executablePath: CHROMIUM,
      headless: true,
      args: CHROMIUM_FLAGS,
      viewport: { width: 1600, height: 1000 },
      timeout: 30_000,
    });
    context.setDefaultTimeout(15_000);
    const page = context.pages()[0] || (await context.newPage());
    page.on('pageerror', (e) => pageErrors.push(e.message));
    page.on('console', (m) => {
      if (m.type() === 'error') pageErrors.push(`console: ${m.text()}`);
    });

    await page.goto(`${base}/?token=${token}`, { waitUntil: 'load' });
    await page.waitForSelector('body[data-ready=true]', { timeout: 15_000 });
    const presets = await page.$$eval('[data-testid=preset] option', (os) => os.map((o) => o.value));
    if (!presets.includes('paper')) throw new Error(`presets: ${presets}`);
    if ((await page.inputValue('[data-testid=preset]')) !== 'paper') throw new Error('paper is not the default preset');

    await page.check('[data-testid=mode-realtime]');
    await page.fill('[data-testid=create-speed]', String(SPEED));
    await page.click('[data-testid=create]');
    await waitFor('the stream to deliver state', 20_000, () =>
      page.evaluate(() => window.__auvswarm.connected && window.__auvswarm.frames > 0));
    const first = await page.evaluate(() => ({ ...window.__auvswarm, session: window.__auvswarm.session }));
    log('session', first.session.id, first.session.state, first.session.mode, 'view:', first.view);
    if (first.view !== 'webgl') throw new Error(`3-D view did not start: ${first.view}`);

    // The paper's scheduled comm loss of AUV-1 at 20 s, and Prim's new tree (cost 19).
    const scheduled = await waitFor('the scheduled 20 s reconfiguration', 60_000, () =>
      page.evaluate(() => window.__auvswarm.events.find(
        (e) => e.reconfiguration && e.reconfiguration.cause === 'comm_loss' && !e.injected)));
    log('scheduled reconfiguration at', scheduled.t, 's, cost', scheduled.reconfiguration.tree_cost);
    if (scheduled.reconfiguration.tree_cost !== 19) throw new Error(`20 s tree cost ${scheduled.reconfiguration.tree_cost}, expected 19`);
    // Wait until the state frames show that tree, so the next change is the click's.
    await waitFor('the view to show the 20 s tree', 10_000, () =>
      page.evaluate(() => window.__auvswarm.tree['1'] === null && window.__auvswarm.tree['2'] === 0));

    const before = await page.evaluate(() => ({
      tree: { ...window.__auvswarm.tree },
      events: window.__auvswarm.events.length,
      treeText: document.querySelector('[data-testid=tree-view]').textContent,
      treeAttr: document.querySelector('[data-testid=tree-view]').dataset.tree,
      logItems: document.querySelectorAll('[data-testid=event-log] [data-testid=event-entry]').length,
    }));
    // An inner vehicle of the tree (one with a child), so its loss must re-parent another.
    const parents = new Set(Object.values(before.tree).filter((p) => p));
    const victim = Object.keys(before.tree).map(Number).find((v) => before.tree[v] !== null && parents.has(v));
    if (!victim) throw new Error(`no inner vehicle in ${JSON.stringify(before.tree)}`);
    log('tree before', JSON.stringify(before.tree), '; comm loss on AUV-' + victim);

    await page.selectOption('[data-testid=vehicle]', String(victim));
    await page.click('[data-testid=inject-comm-loss]');

    await waitFor('the event log to show the injected comm loss and its reconfiguration', 10_000, () =>
      page.evaluate((v) => {
        const items = [...document.querySelectorAll('[data-testid=event-log] [data-testid=event-entry]')];
        const loss = items.some((li) => li.dataset.kind === 'comm_loss' && li.textContent.includes(`AUV-${v}`) && li.textContent.includes('injected'));
        const reconf = items.some((li) => li.dataset.kind === 'reconfiguration' && li.textContent.includes(`(comm_loss AUV-${v})`));
        return loss && reconf;
      }, victim));
    const after = await waitFor('the tree view to drop the vehicle', 10_000, () =>
      page.evaluate((v) => {
        const el = document.querySelector('[data-testid=tree-view]');
        const tree = window.__auvswarm.tree;
        return tree[String(v)] === null && el.textContent.includes(`out of the tree: AUV-1, AUV-${v}`)
          ? { tree: { ...tree }, treeText: el.textContent, treeAttr: el.dataset.tree, events: window.__auvswarm.events.length,
            logItems: document.querySelectorAll('[data-testid=event-log] [data-testid=event-entry]').length }
          : null;
      }, victim));
    if (after.treeAttr === before.treeAttr || after.treeText === before.treeText) throw new Error('the tree view did not change');
    if (after.logItems < before.logItems + 2) throw new Error(`event log grew by ${after.logItems - before.logItems}, expected 2`);
    const orphans = Object.keys(before.tree).filter((c) => before.tree[c] === victim);
    for (const c of orphans) {
      if (after.tree[c] === victim) throw new Error(`AUV-${c} still hangs from the lost AUV-${victim}`);
    }
    log('tree after', JSON.stringify(after.tree));

    // The plots have data, and nothing went wrong on the page.
    await waitFor('five plots with data', 10_000, () => page.evaluate(() =>
      document.querySelectorAll('.uplot').length === 5 && window.__auvswarm.frames > 20));
    const banner = await page.evaluate(() => window.__auvswarm.lastError);
    if (banner) throw new Error(`the page shows an error: ${JSON.stringify(banner)}`);
    if (pageErrors.length) throw new Error(`errors on the page:\n${pageErrors.join('\n')}`);

    await sleep(1500); // let the observer plot's next poll and a redraw land
    mkdirSync(dirname(SCREENSHOT), { recursive: true });
    await page.screenshot({ path: SCREENSHOT });
    log('screenshot', SCREENSHOT);

    // An illegal control (resume while running, or anything once finished) is the API's
    // 409 envelope, shown as code and message.
    await page.click('[data-testid=control-resume]');
    const shown = await waitFor('the error banner', 10_000, () => page.evaluate(() => {
      const box = document.querySelector('[data-testid=error]');
      return !box.hidden && box.textContent.startsWith('conflict:') ? window.__auvswarm.lastError : null;
    }));
    if (!shown.message) throw new Error(`banner without a message: ${JSON.stringify(shown)}`);
    log('error banner', JSON.stringify(shown));
    await page.click('[data-testid=error] button');
    // That 409 was asked for; from here on, nothing may fail on the page.
    pageErrors.length = 0;

    // The paper session is ideal: no link legend, no channel figures.
    const idealShown = await page.evaluate(() => ({
      legend: !document.querySelector('[data-testid=link-legend]').hidden,
      status: document.querySelector('[data-testid=status]').textContent,
    }));
    if (idealShown.legend || idealShown.status.includes('in flight')) {
      throw new Error(`an ideal session shows channel state: ${JSON.stringify(idealShown)}`);
    }
    // The same scenario over the acoustic channel, pasted: the legend and the figures show.
    const paper = await (await fetch(`${base}/v1/presets/paper`, { headers: { authorization: `Bearer ${token}` } })).json();
    paper.scenario.comms = { model: 'acoustic', preset: 'evologics-s2c-18-34' };
    await page.evaluate(() => { document.querySelector('#scenario-box').open = true; });
    await page.fill('[data-testid=scenario]', JSON.stringify({ scenario: paper.scenario }));
    await page.click('[data-testid=create]');
    const acoustic = await waitFor('the link legend and the channel figures', 20_000, () => page.evaluate(() => {
      const legend = document.querySelector('[data-testid=link-legend]');
      const status = document.querySelector('[data-testid=status]').textContent;
      const c = window.__auvswarm.comms;
      return !legend.hidden && c && c.links.length === 15 && /links \d+ \/ 15 up/.test(status)
        ? { counts: legend.dataset.counts, status } : null;
    }));
    log('acoustic session', acoustic.status, acoustic.counts);
    await page.evaluate(() => { document.querySelector('#scenario-box').open = false; });

    // The Sweeps view: the shipped small study, loaded into the editor and cut down.
    await page.click('[data-testid=tab-sweeps]');
    await page.selectOption('[data-testid=study]', 'small');
    await page.click('[data-testid=study-load]');
    const text = await waitFor('the small study in the editor', 10_000, async () => {
      const v = await page.inputValue('[data-testid=sweep-spec]');
      return v.includes('"small"') ? v : null;
    });
    const small = JSON.parse(text);
    small.seeds = { from: 1, count: 2 };
    small.parameters[0] = { pointer: '/duration_s', values: [3] };
    await page.fill('[data-testid=sweep-spec]', JSON.stringify(small, null, 2));
    await page.click('[data-testid=sweep-create]');
    const id = await waitFor('the new sweep selected', 10_000, () =>
      page.evaluate(() => window.__auvswarm.sweeps.selected));
    const rowOf = (sid) => page.evaluate((x) => {
      const row = document.querySelector(`[data-testid=sweep-row][data-id="${x}"]`);
      return row ? { state: row.dataset.state, progress: row.querySelector('[data-testid=sweep-progress]').textContent } : null;
    }, sid);
    const seen = new Set();
    const done = await waitFor('the sweep to finish in its row', 120_000, async () => {
      const r = await rowOf(id);
      if (r) seen.add(`${r.state} ${r.progress}`);
      return r && r.state === 'done' ? r : null;
    });
    log('sweep', id, 'rows seen:', [...seen].join('; '));
    if (done.progress !== '8 / 0 / 8') throw new Error(`progress ${done.progress}, expected 8 / 0 / 8`);
    const table = await waitFor('the success table of 4 groups and 2 comparisons', 15_000, () => page.evaluate(() => {
      const groups = [...document.querySelectorAll('[data-testid=sweep-group]')].map((tr) => tr.textContent);
      const comps = document.querySelectorAll('[data-testid=sweep-comparison]').length;
      return groups.length === 4 && comps === 2 && window.__auvswarm.sweeps.reportDone === 8 ? groups : null;
    }));
    for (const g of table) {
      if (!g.includes('/current/mu') || !/\d\.\d{3} \[\d\.\d{3}, \d\.\d{3}\]/.test(g)) {
        throw new Error(`a group row without its parameters or Wilson interval: ${g}`);
      }
    }
    const figures = await waitFor('the figures inline', 30_000, () => page.evaluate(() => {
      const figs = [...document.querySelectorAll('[data-testid=sweep-figure]')];
      const drawn = figs.filter((f) => f.querySelector('svg text'));
      return figs.length === 4 && drawn.length === 4 && window.__auvswarm.sweeps.figuresDone === 8
        ? figs.map((f) => f.dataset.name) : null;
    }));
    log('figures', figures.join(', '));
    if (!figures.includes('success-heatmap.svg')) throw new Error(`no heat map in ${figures}`);
    mkdirSync(dirname(SWEEPS_SCREENSHOT), { recursive: true });
    await page.screenshot({ path: SWEEPS_SCREENSHOT, fullPage: true });
    log('screenshot', SWEEPS_SCREENSHOT);

    // A long sweep, cancelled from its row.
    await page.fill('[data-testid=sweep-spec]', JSON.stringify({
      name: 'long', base: { preset: 'paper' }, seeds: { from: 1, count: 50 },
    }));
    await page.click('[data-testid=sweep-create]');
    const longId = await waitFor('the long sweep selected', 10_000, () =>
      page.evaluate((first) => {
        const sel = window.__auvswarm.sweeps.selected;
        return sel && sel !== first ? sel : null;
      }, id));
    await page.click(`[data-testid=sweep-row][data-id="${longId}"] [data-testid=sweep-cancel]`);
    const cancelled = await waitFor('the long sweep cancelled', 15_000, async () => {
      const r = await rowOf(longId);
      return r && r.state === 'cancelled' ? r : null;
    });
    log('long sweep', cancelled.state, cancelled.progress);
    const late = await page.evaluate(() => window.__auvswarm.lastError);
    if (late && late.code !== 'conflict') throw new Error(`the page shows an error: ${JSON.stringify(late)}`);
    if (pageErrors.length) throw new Error(`errors on the page:\n${pageErrors.join('\n')}`);
    log('ok');
  } catch (e) {
    if (context) {
      const page = context.pages()[0];
      if (page) {
        mkdirSync(dirname(SCREENSHOT), { recursive: true });
        await page.screenshot({ path: SCREENSHOT }).catch(() => {});
        log('screenshot (failure)', SCREENSHOT);
      }
    }
    if (pageErrors.length) log('page errors:\n' + pageErrors.join('\n'));
    log('server output:\n' + server.output().slice(-4000));
    throw e;
  } finally {
    if (context) await context.close().catch(() => {});
    await stopServer(server);
    rmSync(profile, { recursive: true, force: true });
  }
}

const watchdog = setTimeout(() => {
  console.error('[browser-test] FAILED: overall time limit');
  if (running) running.child.kill('SIGKILL');
  process.exit(1);
}, OVERALL_MS);

main().then(
  () => {
    clearTimeout(watchdog);
  },
  (e) => {
    clearTimeout(watchdog);
    console.error('[browser-test] FAILED:', e.message);
    process.exitCode = 1;
  },
);
