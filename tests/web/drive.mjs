// node drive.mjs JOB.json OUT.json: one headless Chromium (playwright-core, Debian's
// /usr/bin/chromium: never `npx playwright install`) runs the tests' browser tasks in turn.
//
// JOB: {base: 'http://127.0.0.1:PORT', executable: '/usr/bin/chromium', tasks: [...]}, a task being
//   {kind: 'probe', glb: URL, variant, mode, levels, light}: tests/web/probe.html's read-back of E / pi per vertex
//     (per UV-space pixel for a texel-mapped mesh); light: 9 rows of [r, g, b] replacing the file's;
//   {kind: 'page', url: URL, width, height, screenshot: PATH or null, actions: [...]}: the viewer, until
//     <html data-state> is 'ready' or 'error', then the actions on its panel; a screenshot with a
//     transparent background.
// OUT: {results: [one per task: the probe's answer, or {state, notice, noticeClass, meshes,
//   console}], seconds, browser}. A task that fails gives {error}; the run goes on.
import { readFileSync, writeFileSync } from 'node:fs';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
const [jobPath, outPath, modules] = process.argv.slice(2);
const { chromium } = require(`${modules}/playwright-core`);
const job = JSON.parse(readFileSync(jobPath, 'utf8'));
const started = Date.now();
// docs/NOTES-web.md's flags: WebGL2 through SwiftShader, no traffic to hosts this network refuses.
const browser = await chromium.launch({
  executablePath: job.executable || '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync'],
});
const results = [];
for (const task of job.tasks) {
  const page = await browser.newPage({ viewport: { width: task.width || 640, height: task.height || 360 }, deviceScaleFactor: 1 });
  const console_ = [];
  page.on('console', m => { if (m.type() === 'error') console_.push(m.text()); });
  page.on('pageerror', e => console_.push(`pageerror: ${e.message}`));
  const t0 = Date.now();
  try {
    if (task.kind === 'probe') {
      await page.goto(`${job.base}/tests/web/probe.html`);
      await page.waitForFunction(() => window.shprtProbe !== undefined, null, { timeout: 30000 });
      const answer = await page.evaluate(([glb, options]) => window.shprtProbe(glb, options),
        [task.glb, { variant: task.variant, mode: task.mode, levels: task.levels || 'auto', light: task.light || null }]);
      results.push({ ...answer, console: console_, seconds: (Date.now() - t0) / 1000 });
    } else {
      await page.goto(`${job.base}${task.url}`);
      const settled = () => page.waitForFunction(() => ['ready', 'error'].includes(document.documentElement.dataset.state),
        null, { timeout: 60000 });
      await settled();
      // The panel used as a user would: {select: CSS, value} picks an option, {slide: CSS, value} moves a
      // range, {click: CSS} clicks (a checkbox), {hide_panel: true} then hides the panel (as ui=0 does) for
      // the screenshot.
      for (const action of task.actions || []) {
        if (action.select) await page.selectOption(action.select, action.value);
        if (action.slide) {
          await page.$eval(action.slide, (input, value) => {
            input.value = value;
            input.dispatchEvent(new Event('input', { bubbles: true }));
          }, String(action.value));
        }
        if (action.click) await page.click(action.click);
        if (action.hide_panel) await page.evaluate(() => document.body.classList.add('noui'));
        await settled();
      }
      // One more frame, so that anything requested after 'ready' has been drawn.
      await page.evaluate(() => new Promise(resolve => requestAnimationFrame(() => requestAnimationFrame(resolve))));
      const read = await page.evaluate(() => ({
        state: document.documentElement.dataset.state,
        notice: document.getElementById('notice').hidden ? '' : document.getElementById('notice').textContent,
        noticeVisible: !document.getElementById('notice').hidden,
        noticeClass: document.getElementById('notice').className,
        meshes: [...document.querySelectorAll('#meshes li')].map(li => li.textContent),
      }));
      if (task.screenshot) await page.screenshot({ path: task.screenshot, omitBackground: true });
      results.push({ ...read, console: console_, seconds: (Date.now() - t0) / 1000 });
    }
  } catch (error) {
    results.push({ error: String(error && error.stack || error), console: console_ });
  }
  await page.close();
}
const version = browser.version();
await browser.close();
writeFileSync(outPath, JSON.stringify({ results, seconds: (Date.now() - started) / 1000, browser: version }));
