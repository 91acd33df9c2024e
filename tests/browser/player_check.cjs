// Drives the HTML report's motion player in headless Chromium (playwright-core) and
// prints one JSON object of observations; tests/test_report_browser.py judges them.
// usage: node player_check.cjs REPORT.html SCREENSHOT.png
// env: PLAYWRIGHT_CORE (path of the playwright-core package), CHROMIUM (browser binary)
"use strict";
const fs = require("fs");
const os = require("os");
const path = require("path");
const { chromium } = require(process.env.PLAYWRIGHT_CORE || "playwright-core");

const FLAGS = [
  "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
  "--disable-quic",
];

async function main() {
  const [report, shot] = process.argv.slice(2);
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "servoctc-chromium-"));
  const out = { console_errors: [], page_errors: [], requests: [] };
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: FLAGS,
    viewport: { width: 1200, height: 900 },
  });
  try {
    const page = context.pages()[0] || (await context.newPage());
    page.on("console", (m) => { if (m.type() === "error") out.console_errors.push(m.text()); });
    page.on("pageerror", (e) => out.page_errors.push(String(e)));
    page.on("request", (r) => { if (!r.url().startsWith("file:")) out.requests.push(r.url()); });
    await page.goto("file://" + path.resolve(report), { waitUntil: "load" });
    await page.waitForFunction(() => window.servoctcPlayer !== undefined, null, { timeout: 10000 });
    // canvas pixels are kept and compared inside the page (no bulk transfer)
    const snap = (key) => page.evaluate((k) => {
      const c = document.getElementById("stage");
      window[k] = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      return window[k].length / 4;
    }, key);
    const diff = () => page.evaluate(() => {
      const a = window.__before, b = window.__after; let d = 0;
      for (let i = 0; i < a.length; i += 4) {
        if (a[i] !== b[i] || a[i + 1] !== b[i + 1] || a[i + 2] !== b[i + 2]) d++;
      }
      return d;
    });
    out.frames = await page.evaluate(() => window.servoctcPlayer.frames);
    out.svg_figures = await page.locator("section .figure svg").count();
    out.time_before = await page.textContent("#time");
    out.pixels_total = await snap("__before");
    await page.locator("#stage").screenshot({ path: shot.replace(/\.png$/, "-before.png") });
    await page.click("#play");
    out.button_after_play = await page.textContent("#play");
    await page.waitForTimeout(1200);
    out.time_playing = await page.textContent("#time");
    await snap("__after");
    out.pixels_changed = await diff();
    await page.click("#play");
    out.button_after_pause = await page.textContent("#play");
    const paused = await page.textContent("#time");
    await page.waitForTimeout(400);
    out.time_paused_stays = (await page.textContent("#time")) === paused;
    // the slider: jump to the last frame
    await page.evaluate(() => {
      const s = document.getElementById("slider");
      s.value = s.max; s.dispatchEvent(new Event("input"));
    });
    out.time_at_end = await page.textContent("#time");
    // speed 2x from the start: time advances about twice as fast
    await page.evaluate(() => { const s = document.getElementById("slider");
      s.value = 0; s.dispatchEvent(new Event("input")); });
    await page.selectOption("#speed", "2");
    out.speed_value = await page.evaluate(() => document.getElementById("speed").value);
    const t0 = Date.now();
    await page.click("#play");
    out.button_after_fast_play = await page.textContent("#play");
    await page.waitForTimeout(500);
    await page.click("#play");
    out.fast_wall_s = (Date.now() - t0) / 1000;
    out.button_after_fast_pause = await page.textContent("#play");
    out.time_fast = await page.textContent("#time");
    await page.evaluate(() => window.scrollTo(0, 0));
    await page.screenshot({ path: shot, fullPage: false });
    await page.locator("#player").screenshot({ path: shot.replace(/\.png$/, "-player.png") });
  } finally {
    await context.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
  process.stdout.write(JSON.stringify(out) + "\n");
}

main().catch((e) => { process.stderr.write(String(e && e.stack || e) + "\n"); process.exit(1); });
