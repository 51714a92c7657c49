#!/usr/bin/env bash
# Loads a kestrel report.html in headless Chromium, checks that the page's script ran without errors
# (the report marks <body data-report-ready="1"> and records errors in data-report-error) and that
# Chromium logged no JavaScript error, then saves a screenshot.
#
#   scripts/report-screenshot.sh [REPORT.html] [OUT.png]      (defaults: kestrel-demo/report.html, beside it)
#
# Needs Debian's `chromium` package (apt-get install chromium). Exit status non-zero on any error.
set -euo pipefail

report=${1:-kestrel-demo/report.html}
out=${2:-${report%.html}.png}
[ -f "$report" ] || { echo "error: $report not found (run: cargo run --release -- demo)" >&2; exit 1; }

browser=""
for b in chromium chromium-browser google-chrome; do
  if command -v "$b" >/dev/null 2>&1; then browser=$b; break; fi
done
[ -n "$browser" ] || { echo "error: no chromium found (apt-get install chromium)" >&2; exit 1; }

url="file://$(cd "$(dirname "$report")" && pwd)/$(basename "$report")"
profile=$(mktemp -d)
logs=$(mktemp)
trap 'rm -rf "$profile" "$logs"' EXIT
# Flags for a closed network and a root user (see the project's machine notes): no sandbox, no GPU,
# no background connections, a fresh profile.
flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking
       --disable-component-update --disable-sync --user-data-dir="$profile" --enable-logging=stderr --v=0)

dom=$("$browser" "${flags[@]}" --virtual-time-budget=3000 --dump-dom "$url" 2>"$logs")
if ! grep -q 'data-report-ready="1"' <<<"$dom"; then
  echo "error: the report's script did not finish (no data-report-ready)" >&2
  grep -i "console\|uncaught" "$logs" >&2 || true
  exit 1
fi
if grep -q 'data-report-error="' <<<"$dom"; then
  echo "error: script error in the report: $(grep -o 'data-report-error="[^"]*"' <<<"$dom")" >&2
  exit 1
fi
if grep -E "Uncaught|CONSOLE.*(Error|error)" "$logs" >&2; then
  echo "error: JavaScript errors logged while loading $report" >&2
  exit 1
fi

"$browser" "${flags[@]}" --hide-scrollbars --window-size=1400,2600 --virtual-time-budget=2000 \
  --screenshot="$out" "$url" 2>>"$logs" >/dev/null
[ -s "$out" ] || { echo "error: no screenshot written" >&2; exit 1; }
echo "report loaded without errors; screenshot: $out"
