// The browser every check here drives: headless Chromium through playwright-core, started
// with the flags this machine's closed network needs (no background connections) and a
// throw-away profile, and pages whose console errors, page errors and requests to
// anything but file:// are collected into an `out` object the tests judge.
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

// The browser with a page size of `viewport`; `close()` ends it and removes its profile.
async function launch(viewport) {
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "servoctc-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: FLAGS,
    viewport,
  });
  const close = async () => {
    await context.close();
    fs.rmSync(profile, { recursive: true, force: true });
  };
  return { context, close };
}

// Collect `page`'s console errors, page errors and outside requests into `out`.
function watch(page, out) {
  page.on("console", (m) => { if (m.type() === "error") out.console_errors.push(m.text()); });
  page.on("pageerror", (e) => out.page_errors.push(String(e)));
  page.on("request", (r) => { if (!r.url().startsWith("file:")) out.requests.push(r.url()); });
  return page;
}

// The HTML `file` (a report or a workspace page) open in the browser's first page, watched
// into `out`, once its player (window.servoctcPlayer) is up.
async function openPlayer(context, file, out) {
  const page = watch(context.pages()[0] || (await context.newPage()), out);
  await page.goto("file://" + path.resolve(file), { waitUntil: "load" });
  await page.waitForFunction(() => window.servoctcPlayer !== undefined, null, { timeout: 10000 });
  return page;
}

module.exports = { launch, watch, openPlayer };
