// Opens pages of the built documentation site from file:// in headless Chromium
// (playwright-core) and prints one JSON object of observations per page;
// tests/test_docs_site.py judges them.
// usage: node site_check.cjs SITE_DIR SHOT_DIR PAGE...   (PAGE relative to SITE_DIR)
// env: PLAYWRIGHT_CORE (path of the playwright-core package), CHROMIUM (browser binary)
"use strict";
const path = require("path");
const { launch, watch } = require("./browser.cjs");

async function main() {
  const [site, shots, ...pages] = process.argv.slice(2);
  const browser = await launch({ width: 1280, height: 1000 });
  const results = {};
  try {
    for (const rel of pages) {
      const out = { console_errors: [], page_errors: [], requests: [], failed: [] };
      const page = watch(await browser.context.newPage(), out);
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
    await browser.close();
  }
  process.stdout.write(JSON.stringify(results) + "\n");
}

main().catch((e) => { console.error(e); process.exit(1); });
