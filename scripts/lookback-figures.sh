#!/usr/bin/env bash
# Reproduces the look-back tables and plots of docs/lookback-measurements.md from the shared data:
#
#   1. BlurCar2, virtual clock, every mode, skips 0-9 (IoU TP, NCD TP; the papers' Fig. 7 shape);
#   2. vtest, virtual clock, every mode, skips 0-9 (HOTA / IDF1 against every-frame at skip 0);
#   3. BlurCar2, real time with YOLOX-Nano on tract (measured latencies), skips 0, 2, 4, 6, 9
#      (skipped with a notice when the model is missing).
# All three take about 3 minutes on two cores.
#
#   scripts/lookback-figures.sh [OUT_DIR]          (default: lookback-figures/)
#
# Each step writes NAME.json (the `--json` table), NAME.png (`--plot`) and NAME.txt (the printed table).
# The data root is $KESTREL_SHARED_DATA, else ../shared/data; the binary is $KESTREL_BIN, else a release
# build of this checkout. Real-time figures depend on the machine and its load: run on a quiet one.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-lookback-figures}
data=${KESTREL_SHARED_DATA:-$root/../shared/data}
[ -f "$data/MANIFEST.md" ] || { echo "error: shared data not found at $data (set KESTREL_SHARED_DATA)" >&2; exit 1; }
if [ -n "${KESTREL_BIN:-}" ]; then
  k=$KESTREL_BIN
else
  (cd "$root" && cargo build --release --quiet)
  k=${CARGO_TARGET_DIR:-$root/target}/release/kestrel
fi
mkdir -p "$out"

blurcar2=(--frames "$data/OTB/BlurCar2/img" --gt "$data/OTB/BlurCar2/groundtruth_rect.txt" --gt-format otb)
all_modes=lookback,lookback-plus,motion-off,roi-every-frame,full-frame-flow,every-frame,interp-delayed

sweep() { # NAME ARGS... : one sweep, its JSON, plot and printed table
  local name=$1; shift
  echo "== $name" >&2
  "$k" lookback "$@" --quiet --json "$out/$name.json" --plot "$out/$name.png" > "$out/$name.txt"
}

sweep blurcar2-virtual "${blurcar2[@]}" --dets "$data/reference/yolox_blurcar2/dets.txt" \
  --modes "$all_modes" --skips 0-9
sweep vtest-virtual --frames "$data/video/vtest_frames" --dets "$data/reference/yolox_vtest/vtest_dets.txt" \
  --fps 10 --modes "$all_modes" --skips 0-9
model=$data/models/yolox_nano.onnx
if [ -f "$model" ]; then
  sweep blurcar2-onnx-real "${blurcar2[@]}" --model "$model" --arch yolox --classes car --clock real --fps 30 \
    --modes lookback,lookback-plus,motion-off,every-frame --skips 0,2,4,6,9
else
  echo "notice: $model missing: the real-time sweep with the ONNX detector is skipped" >&2
fi
echo "wrote $(ls "$out" | wc -l) files to $out/" >&2
