// Drives the HTML report's player of a model with joints in headless Chromium
// (playwright-core) and prints one JSON object: the joints the player knows, the canvas
// pixels of their centres and the colour there, at the first and the last frame, and the
// legend; tests/test_report_browser.py judges them.
// usage: node joint_check.cjs REPORT.html SCREENSHOT.png
// env: PLAYWRIGHT_CORE (path of the playwright-core package), CHROMIUM (browser binary)
"use strict";
const { launch, openPlayer } = require("./browser.cjs");

async function main() {
  const [report, shot] = process.argv.slice(2);
  const out = { console_errors: [], page_errors: [], requests: [] };
  const browser = await launch({ width: 1200, height: 900 });
  try {
    const page = await openPlayer(browser.context, report, out);
    const look = () => page.evaluate(() => {
      const api = window.servoctcPlayer, c = document.getElementById("stage");
      const g = c.getContext("2d");
      const px = api.jointPixels();
      return {
        frame: api.frame,
        pixels: px,
        colors: px.map((p) => Array.from(g.getImageData(Math.round(p[0]), Math.round(p[1]), 1, 1).data.slice(0, 3))),
      };
    });
    out.joints = await page.evaluate(() => window.servoctcPlayer.joints);
    out.first = await look();
    await page.evaluate(() => {
      const s = document.getElementById("slider");
      s.value = s.max; s.dispatchEvent(new Event("input"));
    });
    out.last = await look();
    out.legend = await page.textContent("#legend");
    await page.locator("#stage").screenshot({ path: shot });
  } finally {
    await browser.close();
  }
  console.log(JSON.stringify(out));
}

main().catch((e) => { console.error(e); process.exit(1); });
