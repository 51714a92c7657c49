#!/usr/bin/env bash
# Builds every cargo-fuzz target in fuzz/fuzz_targets/ and runs each for SECONDS (default 60), then prints
# a table of executions and findings per target. Exit 0 when nothing crashed (docs/fuzz.md).
#
#   scripts/fuzz.sh [SECONDS]
#
# Environment:
#   FUZZ_TARGETS      space-separated subset of targets (default: all)
#   FUZZ_SANITIZER    none (default: the readers are safe Rust; panics, overflows and the allocation bound
#                     are checked without it, at twice the speed) or address
#   FUZZ_TARGET_DIR   cargo's target directory for the fuzz build (default: fuzz/target)
#   FUZZ_MAX_LEN      largest input libFuzzer generates, bytes (default 4096)
# Findings are written by libFuzzer to fuzz/artifacts/<target>/ (crash-*, oom-*, timeout-*, leak-*);
# reproduce one with `<binary> fuzz/artifacts/<target>/<file>`.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-60}
sanitizer=${FUZZ_SANITIZER:-none}
target_dir=${FUZZ_TARGET_DIR:-$PWD/fuzz/target}
max_len=${FUZZ_MAX_LEN:-4096}
all_targets=$(cd fuzz/fuzz_targets && ls ./*.rs | sed 's|^\./||; s|\.rs$||')
targets=${FUZZ_TARGETS:-$all_targets}

command -v cargo-fuzz >/dev/null || {
  echo "error: cargo-fuzz is not installed (cargo install cargo-fuzz)" >&2
  exit 2
}

build_start=$(date +%s)
(cd fuzz && cargo +nightly fuzz build -O --sanitizer "$sanitizer" --target-dir "$target_dir")
echo "fuzz build: $(($(date +%s) - build_start)) s (sanitizer: $sanitizer)"
bin_dir="$target_dir/x86_64-unknown-linux-gnu/release"

# Seeds: the committed hand-made ones, the malformed fixtures and excerpts of the shared data.
scripts/fuzz-seeds.sh >/dev/null

log_dir=$(mktemp -d)
trap 'rm -rf "$log_dir"' EXIT
printf '%-18s %8s %12s %9s %7s %9s\n' target seconds executions exec/s corpus findings > "$log_dir/table"
total_exec=0
total_found=0
for t in $targets; do
  corpus="fuzz/corpus/$t"
  artifacts="fuzz/artifacts/$t"
  mkdir -p "$corpus" "$artifacts"
  before=$(find "$artifacts" -type f | wc -l)
  start=$(date +%s)
  # -timeout: an input taking over 10 s is a finding (a hang); -rss_limit_mb: libFuzzer's own memory cap,
  # far above the targets' allocation bound (which panics first).
  set +e
  "$bin_dir/$t" "$corpus" -max_total_time="$seconds" -max_len="$max_len" \
    -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$artifacts/" \
    >"$log_dir/$t.log" 2>&1
  rc=$?
  set -e
  took=$(($(date +%s) - start))
  exec=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log_dir/$t.log" | tail -1)
  exec=${exec:-0}
  found=$(($(find "$artifacts" -type f | wc -l) - before))
  if [ "$rc" -ne 0 ] && [ "$found" -eq 0 ]; then
    found=1 # died without an artifact (build or start failure): show its log
  fi
  if [ "$found" -gt 0 ]; then
    echo "=== $t: exit $rc" >&2
    grep -m1 -A1 -E 'panicked at|ERROR: libFuzzer' "$log_dir/$t.log" >&2 || tail -20 "$log_dir/$t.log" >&2
    grep 'Test unit written to' "$log_dir/$t.log" | tail -1 >&2 || true
  fi
  rate=$((exec / (took > 0 ? took : 1)))
  printf '%-18s %8d %12d %9d %7d %9d\n' "$t" "$took" "$exec" "$rate" "$(find "$corpus" -type f | wc -l)" \
    "$found" >> "$log_dir/table"
  total_exec=$((total_exec + exec))
  total_found=$((total_found + found))
done
printf '%-18s %8s %12d %9s %7s %9d\n' total "" "$total_exec" "" "" "$total_found" >> "$log_dir/table"
cat "$log_dir/table"
[ "$total_found" -eq 0 ]
