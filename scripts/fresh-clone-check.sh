#!/usr/bin/env bash
# What a newcomer does: clone kestrel into an empty temporary directory and run the README's two
# commands there, with a fresh build directory (nothing reused from this checkout):
#
#   cargo run --release -- demo
#   cargo test --all-features
#
# and then the README's Python lines in a fresh venv: the wheel built with maturin, installed with pip, and
# examples/python/track_video.py run with it.
#
# Not part of the test suite: it builds everything from scratch (tens of minutes on two cores).
#
#   scripts/fresh-clone-check.sh [--keep] [--seed-target DIR]
#
# --keep leaves the clone and its build for inspection; --seed-target DIR starts the clone's build directory
# from a copy of DIR (a cache of compiled dependencies) instead of empty, to save the long dependency build
# (the clone itself and kestrel are still built fresh).
#
# The clone's tests find the shared data through KESTREL_SHARED_DATA, set here to this checkout's
# ../shared/data when that exists (a fresh clone elsewhere has none: those tests skip).
set -euo pipefail

keep=0
seed=""
while [ $# -gt 0 ]; do
  case "$1" in
    --keep) keep=1 ;;
    --seed-target) seed=$2; shift ;;
    *) echo "usage: $0 [--keep] [--seed-target DIR]" >&2; exit 2 ;;
  esac
  shift
done
repo=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/kestrel-fresh.XXXXXX")
if [ "$keep" = 0 ]; then trap 'rm -rf "$tmp"' EXIT; fi

echo "== cloning $repo into $tmp/kestrel"
git clone -q "$repo" "$tmp/kestrel"
cd "$tmp/kestrel"
git log -1 --format='   at %h %s'

demo_cmd="cargo run --release -- demo"
test_cmd="cargo test --all-features"
for c in "$demo_cmd" "$test_cmd"; do
  grep -qF -- "$c" README.md 2>/dev/null || echo "warning: README.md does not show \`$c\`"
done

export CARGO_TARGET_DIR="$tmp/target"
if [ -n "$seed" ]; then
  echo "== build directory seeded from $seed (dependencies only are reused)"
  cp -a "$seed" "$CARGO_TARGET_DIR"
fi
if [ -z "${KESTREL_SHARED_DATA:-}" ] && [ -f "$repo/../shared/data/MANIFEST.md" ]; then
  export KESTREL_SHARED_DATA="$repo/../shared/data"
fi

echo "== $demo_cmd"
start=$(date +%s)
$demo_cmd
echo "== demo command finished after $(( $(date +%s) - start )) s (including the build)"
for f in kestrel-demo/report.html kestrel-demo/results.json kestrel-demo/sequence/gt/gt.txt; do
  [ -s "$f" ] || { echo "error: $f missing after the demo" >&2; exit 1; }
done
# The demo alone, now that it is built.
start=$(date +%s)
$demo_cmd --quiet --out kestrel-demo-2 >/dev/null
echo "== second demo run (built): $(( $(date +%s) - start )) s"

echo "== $test_cmd"
start=$(date +%s)
$test_cmd
echo "== tests finished after $(( $(date +%s) - start )) s"
echo "== Python: the README's wheel in a fresh venv, then examples/python/track_video.py"
start=$(date +%s)
python3 -m venv "$tmp/venv"
"$tmp/venv/bin/pip" install -q --disable-pip-version-check maturin==1.16.0 supervision==0.33.4 opencv-python
"$tmp/venv/bin/maturin" build --release -q -m python/Cargo.toml --out dist
"$tmp/venv/bin/pip" install -q --disable-pip-version-check dist/kestrel-*.whl
echo "== wheel built and installed after $(( $(date +%s) - start )) s"
(cd "$tmp" && "$tmp/venv/bin/python" "$tmp/kestrel/examples/python/track_video.py" --out "$tmp/tracks.mp4")
[ -s "$tmp/tracks.mp4" ] || { echo "error: track_video.py wrote no $tmp/tracks.mp4" >&2; exit 1; }
echo "fresh-clone check passed"
