// `twosq view` in headless Chromium (Debian's chromium, driven by playwright-core): a run of the example pair with a
// gltf exporter is served, the page loads with no console error, no page error and no failed request, moving the
// time slider changes the rendered mesh, and neither picture is blank.
// usage: node viewer_test.cjs TWOSQ_EXE SOURCE_DIR NODE_MODULES WORK_DIR      exit 0 pass, 1 fail, 77 skipped
'use strict';
const { spawn, spawnSync } = require('child_process');
const fs = require('fs');
const path = require('path');

const [twosq, source, nodeModules, work] = process.argv.slice(2);
const chromiumPath = process.env.TWOSQ_CHROMIUM || '/usr/bin/chromium';
if (!fs.existsSync(chromiumPath)) {
  console.log(`viewer_test: ${chromiumPath} is not installed; skipped`);
  process.exit(77);
}
const { chromium } = require(path.resolve(nodeModules, 'playwright-core'));

const t0 = Date.now();
const elapsed = () => ((Date.now() - t0) / 1000).toFixed(1) + ' s';

function fail(message) {
  console.error('viewer_test: FAILED: ' + message);
  process.exitCode = 1;
}

async function main() {
  fs.rmSync(work, { recursive: true, force: true });
  fs.mkdirSync(work, { recursive: true });
  // The pair: the example's S0 and a copy of it moved by half its length along x (a motion no picture can miss).
  const data = path.join(source, 'examples', 'data');
  const lines = fs.readFileSync(path.join(data, 'bull_s0.off'), 'utf8').split('\n');
  const [vertices] = lines[1].trim().split(/\s+/).map(Number);
  const xs = lines.slice(2, 2 + vertices).map((l) => Number(l.trim().split(/\s+/)[0]));
  const shift = 0.5 * (Math.max(...xs) - Math.min(...xs));
  for (let i = 2; i < 2 + vertices; ++i) {
    const v = lines[i].trim().split(/\s+/).map(Number);
    lines[i] = `${v[0] + shift} ${v[1]} ${v[2]}`;
  }
  fs.writeFileSync(path.join(work, 'moved.off'), lines.join('\n'));
  const config = path.join(work, 'graph.yaml');
  fs.writeFileSync(config, `run: {seed: 0, threads: 2}
nodes:
  source: {stage: generator, plugin: mesh_file, params: {path: ${data}/bull_s0.off}}
  target: {stage: generator, plugin: mesh_file, params: {path: ${path.join(work, 'moved.off')}}}
  match: {stage: matcher, plugin: correspondence_file, inputs: {source: source, target: target}, params: {mode: identity}}
  deform: {stage: deformer, plugin: linear_interpolation, inputs: {source: source, target: target, correspondences: match}}
  animation: {stage: exporter, plugin: gltf, inputs: {deformation: deform}, params: {frames: 10}}
`);
  const run = path.join(work, 'run');
  const made = spawnSync(twosq, ['run', config, '--out', run], { encoding: 'utf8' });
  if (made.status !== 0) return fail('twosq run: ' + made.stderr);

  const server = spawn(twosq, ['view', run], { stdio: ['ignore', 'pipe', 'pipe'] });
  let browser = null;
  try {
    const url = await new Promise((resolve, reject) => {
      let out = '';
      const timer = setTimeout(() => reject(new Error('no URL from twosq view within 30 s: ' + out)), 30000);
      server.stdout.on('data', (chunk) => {
        out += chunk;
        const m = out.match(/http:\/\/127\.0\.0\.1:\d+\//);
        if (m) clearTimeout(timer), resolve(m[0]);
      });
      server.on('exit', (code) => reject(new Error('twosq view exited with ' + code + ': ' + out)));
    });
    if (!fs.existsSync(path.join(run, 'view.html'))) fail('twosq view wrote no view.html');
    console.log(`viewer_test: serving ${url} (${elapsed()})`);

    browser = await chromium.launch({
      executablePath: chromiumPath,
      args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
    });
    const page = await browser.newPage({ viewport: { width: 800, height: 600 } });
    const problems = [];
    page.on('console', (m) => { if (m.type() === 'error') problems.push('console error: ' + m.text()); });
    page.on('pageerror', (e) => problems.push('page error: ' + e.message));
    page.on('requestfailed', (r) => problems.push('request failed: ' + r.url()));
    page.on('response', (r) => { if (r.status() >= 400) problems.push(`HTTP ${r.status()}: ${r.url()}`); });
    await page.goto(url);
    await page.waitForFunction(() => window.twosqViewer && window.twosqViewer.ready, null, { timeout: 60000 });
    const info = await page.evaluate(() => ({ duration: window.twosqViewer.duration, frames: window.twosqViewer.frames }));
    console.log(`viewer_test: loaded: ${info.frames} frames over ${info.duration.toFixed(3)} s (${elapsed()})`);
    if (info.frames !== 10) fail(`the page shows ${info.frames} frames, not 10`);

    // Pause, then put the slider at the start and at the end; after each, the sequence's pixels (the top 70 %).
    await page.click('#play');
    // Each picture's pixels stay in the page (window.grabs): only the figures come back.
    const grab = async (value, name) => {
      await page.fill('#time', String(value));
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
      await page.screenshot({ path: path.join(work, name) });
      return page.evaluate((name) => {
        const c = document.getElementById('canvas');
        const w = c.width, h = Math.round(c.height * 0.7);
        const copy = document.createElement('canvas');
        copy.width = c.width, copy.height = c.height;
        const g = copy.getContext('2d');
        g.drawImage(c, 0, 0);
        const foreground = (p) => {
          let n = 0;
          for (let i = 0; i < p.length; i += 4) n += p[i] < 240 || p[i + 1] < 240 || p[i + 2] < 240;
          return n;
        };
        const top = g.getImageData(0, 0, w, h).data, below = g.getImageData(0, h, c.width, c.height - h).data;
        window.grabs = window.grabs || {};
        window.grabs[name] = top;
        return { area: w * h, foreground: foreground(top), belowArea: below.length / 4, belowForeground: foreground(below),
                 label: document.getElementById('label').textContent };
      }, name);
    };
    const start = await grab(0, 'view_t0.png');
    const end = await grab(1000, 'view_t1.png');
    const changed = await page.evaluate(() => {
      const a = window.grabs['view_t0.png'], b = window.grabs['view_t1.png'];
      let n = 0;
      for (let i = 0; i < a.length; i += 4)
        n += Math.max(Math.abs(a[i] - b[i]), Math.abs(a[i + 1] - b[i + 1]), Math.abs(a[i + 2] - b[i + 2])) > 40;
      return n;
    });
    console.log(`viewer_test: slider at 0: "${start.label}"; at 1000: "${end.label}"`);
    const area = start.area, f0 = start.foreground, f1 = end.foreground;
    console.log(`viewer_test: foreground ${f0} and ${f1} of ${area} pixels, ${changed} changed; keyframes ` +
                `${start.belowForeground} of ${start.belowArea} pixels`);
    if (f0 < 0.02 * area || f1 < 0.02 * area) fail('the sequence view is blank');
    if (changed < 0.25 * Math.min(f0, f1)) fail('moving the slider did not change the rendered mesh');
    if (start.belowForeground < 0.02 * start.belowArea) fail('the keyframe views are blank');
    if (!/frame 0 of 10/.test(start.label) || !/frame 9 of 10/.test(end.label)) fail('the label does not follow the slider');
    for (const p of problems) fail(p);
  } finally {
    if (browser) await browser.close();
    server.kill('SIGTERM');
  }
}

main().then(() => {
  if (!process.exitCode) console.log(`viewer_test: passed (${elapsed()})`);
}, (e) => {
  fail(e.stack || String(e));
});
