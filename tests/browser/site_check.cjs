// Opens pages of the built documentation site from file:// in headless Chromium
// (playwright-core) and prints one JSON object of observations per page;
// tests/test_docs_site.py judges them.
// usage: node site_check.cjs SITE_DIR SHOT_DIR PAGE...   (PAGE relative to SITE_DIR)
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
  const [site, shots, ...pages] = process.argv.slice(2);
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "servoctc-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: FLAGS,
    viewport: { width: 1280, height: 1000 },
  });
  const results = {};
  try {
    for (const rel of pages) {
      const out = { console_errors: [], page_errors: [], requests: [], failed: [] };
      const page = await context.newPage();
      page.on("console", (m) => { if (m.type() === "error") out.console_errors.push(m.text()); });
      page.on("pageerror", (e) => out.page_errors.push(String(e)));
      page.on("request", (r) => { if (!r.url().startsWith("file:")) out.requests.push(r.url()); });
      page.on("requestfailed", (r) => out.failed.push(r.url()));
      const [file, query] = rel.split("?");
      const url = "file://" + path.resolve(site, file) + (query ? "?" + query : "");
      await page.goto(url, { waitUntil: "load" });
      if (file.endsWith("search.html")) {
        // the search index loads from searchindex.js; results appear asynchronously
        await page.waitForFunction(
          () => document.querySelectorAll("#search-results li").length > 0,
          null, { timeout: 20000 },
        ).catch(() => {});
      }
      out.title = await page.title();
      out.images = await page.evaluate(() => Array.from(document.images).map((i) => ({
        src: i.getAttribute("src"), ok: i.complete && i.naturalWidth > 0,
      })));
      out.search_results = await page.evaluate(
        () => document.querySelectorAll("#search-results li").length);
      out.stylesheets = await page.evaluate(() => document.styleSheets.length);
      const name = file.replace(/[\/.]/g, "_") + ".png";
      await page.screenshot({ path: path.join(shots, name), fullPage: false });
      out.screenshot = name;
      results[rel] = out;
      await page.close();
    }
  } finally {
    await context.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
  process.stdout.write(JSON.stringify(results) + "\n");
}

main().catch((e) => { console.error(e); process.exit(1); });
