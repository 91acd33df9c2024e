#!/usr/bin/env bash
# Set-up of the report's browser test (called by `make test`, so CI runs it too).
#   * Debian's chromium, with apt-get, when it is missing and we are root (or have sudo -n);
#   * playwright-core from the npm registry into .node/ (gitignored), used as a driver only:
#     it never downloads a browser, it launches /usr/bin/chromium.
# Best effort: what cannot be installed leaves tests/test_report_browser.py skipped, and
# the test says why. SERVOCTC_NO_BROWSER_SETUP=1 skips this script.
set -u
cd "$(dirname "$0")/../.."
PLAYWRIGHT_CORE_VERSION=1.66.0
log=out/browser-setup.log
mkdir -p out
[ "${SERVOCTC_NO_BROWSER_SETUP:-0}" = 1 ] && { echo "browser setup: skipped (SERVOCTC_NO_BROWSER_SETUP=1)"; exit 0; }

if ! command -v chromium >/dev/null 2>&1 && [ ! -x /usr/bin/chromium ]; then
  as_root=""
  can_install=1
  if [ "$(id -u)" != 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
      as_root="sudo -n"
    else
      can_install=0
      echo "browser setup: chromium is missing and neither root nor sudo is available"
    fi
  fi
  if [ "$can_install" = 1 ]; then
    echo "browser setup: installing Debian's chromium (apt-get, log in $log)"
    start=$SECONDS
    if $as_root apt-get update -qq >>"$log" 2>&1 &&
      $as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        chromium >>"$log" 2>&1; then
      echo "browser setup: chromium installed in $((SECONDS - start)) s"
    else
      echo "browser setup: apt-get install chromium failed (see $log)"
    fi
  fi
fi

pkg=.node/node_modules/playwright-core/package.json
if [ ! -f "$pkg" ] || ! grep -q "\"version\": \"$PLAYWRIGHT_CORE_VERSION\"" "$pkg"; then
  if command -v npm >/dev/null 2>&1; then
    echo "browser setup: npm install playwright-core@$PLAYWRIGHT_CORE_VERSION into .node/"
    mkdir -p .node
    npm install --prefix .node --no-save --no-package-lock --no-audit --no-fund --silent \
      "playwright-core@$PLAYWRIGHT_CORE_VERSION" >>"$log" 2>&1 ||
      echo "browser setup: npm install playwright-core failed (see $log)"
  else
    echo "browser setup: npm is missing; the browser test will be skipped"
  fi
fi
exit 0
