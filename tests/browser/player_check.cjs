// Drives the HTML report's motion player in headless Chromium (playwright-core) and
// prints one JSON object of observations; tests/test_report_browser.py judges them.
// usage: node player_check.cjs REPORT.html SCREENSHOT.png [spatial]
// With "spatial" it first orbits the 3D view (drag), zooms (wheel), picks the top view
// (button) and resets (double-click), each observed as the view's angles and canvas pixels.
// env: PLAYWRIGHT_CORE (path of the playwright-core package), CHROMIUM (browser binary)
"use strict";
const { launch, openPlayer } = require("./browser.cjs");

async function main() {
  const [report, shot, mode] = process.argv.slice(2);
  const out = { console_errors: [], page_errors: [], requests: [] };
  const browser = await launch({ width: 1200, height: 900 });
  try {
    const page = await openPlayer(browser.context, report, out);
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
    out.dim = await page.evaluate(() => window.servoctcPlayer.dim);
    if (mode === "spatial") await orbit(page, snap, diff, out, shot);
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
    await browser.close();
  }
  process.stdout.write(JSON.stringify(out) + "\n");
}

// the 3D view: drag, wheel, a named view, double-click; the time must stay where it is
async function orbit(page, snap, diff, out, shot) {
  const view = () => page.evaluate(() => window.servoctcPlayer.view);
  await page.evaluate(() => window.servoctcPlayer.show(350));
  out.orbit_time = await page.textContent("#time");
  out.view_start = await view();
  out.view_text_start = await page.textContent("#view");
  const box = await page.locator("#stage").boundingBox();
  const x = box.x + box.width / 2, y = box.y + box.height / 2;
  out.drag_css_px = [120, 60];
  out.canvas_px_per_css_px = await page.evaluate(() => {
    const c = document.getElementById("stage"); return c.width / c.getBoundingClientRect().width;
  });
  await snap("__before");
  await page.mouse.move(x, y);
  await page.mouse.down();
  await page.mouse.move(x + 120, y + 60, { steps: 8 });
  await page.mouse.up();
  await snap("__after");
  out.view_dragged = await view();
  out.basis_dragged = await page.evaluate(() => window.servoctcPlayer.basis());
  out.pixels_changed_drag = await diff();
  out.view_text_dragged = await page.textContent("#view");
  await page.locator("#stage").screenshot({ path: shot.replace(/\.png$/, "-dragged.png") });
  // the projection against the basis: a step along right, up, toward the viewer
  out.proj_steps = await page.evaluate(() => {
    const P = window.servoctcPlayer, B = P.basis(), p = [0.1, -0.2, -1.0], a = P.project(p);
    return B.map((r) => { const q = P.project(p.map((x, k) => x + r[k])); return [q[0] - a[0], q[1] - a[1]]; });
  });
  out.time_after_drag = await page.textContent("#time");
  await snap("__before");
  await page.mouse.move(x, y);
  await page.mouse.wheel(0, -400);
  await page.waitForTimeout(100);
  await snap("__after");
  out.view_zoomed = await view();
  out.pixels_changed_zoom = await diff();
  await page.click('#views button[data-view="top"]');
  out.view_top = await view();
  out.view_text_top = await page.textContent("#view");
  out.basis_top = await page.evaluate(() => window.servoctcPlayer.basis());
  await page.locator("#stage").screenshot({ path: shot.replace(/\.png$/, "-top.png") });
  await page.focus("#stage");
  await page.keyboard.press("ArrowRight");
  await page.keyboard.press("ArrowDown");
  await page.keyboard.press("-");
  out.view_keys = await view();
  await page.dblclick("#stage");
  out.view_reset = await view();
  out.time_after_orbit = await page.textContent("#time");
  await page.evaluate(() => { const s = document.getElementById("slider");
    s.value = 0; s.dispatchEvent(new Event("input")); });
}

main().catch((e) => { process.stderr.write(String(e && e.stack || e) + "\n"); process.exit(1); });
