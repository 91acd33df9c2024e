// Drives servoctc workspace's workspace.html (the feasible poses in the report's player) in
// headless Chromium (playwright-core) and prints one JSON object of observations;
// tests/test_workspace_browser.py judges them.
// usage: node workspace_check.cjs WORKSPACE.html SCREENSHOT.png
// Observes: console and page errors, network requests, the workspace's point count, the
// share of points whose pixel at their projection has their own margin colour (drawn
// where the player says), before and after an orbit (a drag), and the pixels changed.
// env: PLAYWRIGHT_CORE (path of the playwright-core package), CHROMIUM (browser binary)
"use strict";
const { launch, openPlayer } = require("./browser.cjs");

async function main() {
  const [page_path, shot] = process.argv.slice(2);
  const out = { console_errors: [], page_errors: [], requests: [] };
  const browser = await launch({ width: 1200, height: 900 });
  try {
    const page = await openPlayer(browser.context, page_path, out);
    // the share of the points whose centre pixel has the point's margin colour
    const onColour = () => page.evaluate(() => {
      const api = window.servoctcPlayer, ws = api.workspace;
      const c = document.getElementById("stage"), ctx = c.getContext("2d");
      const img = ctx.getImageData(0, 0, c.width, c.height).data;
      let hit = 0;
      for (let i = 0; i < ws.points.length; i++) {
        const p = api.project(ws.points[i]), x = Math.round(p[0] - 0.5), y = Math.round(p[1] - 0.5);
        if (x < 0 || y < 0 || x >= c.width || y >= c.height) continue;
        const k = 4 * (y * c.width + x);
        const rgb = "rgb(" + img[k] + "," + img[k + 1] + "," + img[k + 2] + ")";
        if (rgb === ws.color(ws.margins[i])) hit++;
      }
      window.__snap = img;
      return hit / ws.points.length;
    });
    out.dim = await page.evaluate(() => window.servoctcPlayer.dim);
    out.count = await page.evaluate(() => window.servoctcPlayer.workspace.count);
    out.margin_max = await page.evaluate(() => window.servoctcPlayer.workspace.margin_max);
    out.on_colour = await onColour();
    await page.locator("#stage").screenshot({ path: shot });
    if (out.dim === 3) {
      const box = await page.locator("#stage").boundingBox();
      const x0 = box.x + box.width / 2, y0 = box.y + box.height / 2;
      await page.mouse.move(x0, y0);
      await page.mouse.down();
      await page.mouse.move(x0 + 150, y0 + 40, { steps: 6 });
      await page.mouse.up();
      out.pixels_changed_orbit = await page.evaluate(() => {
        const a = window.__snap, c = document.getElementById("stage");
        const b = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
        let d = 0;
        for (let i = 0; i < a.length; i += 4) if (a[i] !== b[i] || a[i + 1] !== b[i + 1] || a[i + 2] !== b[i + 2]) d++;
        return d;
      });
      out.on_colour_orbit = await onColour();
      out.view_orbit = await page.evaluate(() => window.servoctcPlayer.view);
      await page.locator("#stage").screenshot({ path: shot.replace(/\.png$/, "-orbit.png") });
    }
  } finally {
    await browser.close();
  }
  process.stdout.write(JSON.stringify(out) + "\n");
}

main().catch((e) => { process.stderr.write(String(e && e.stack || e) + "\n"); process.exit(1); });
