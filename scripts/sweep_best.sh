#!/usr/bin/env bash
# The sweep behind `--tracker best`'s settings (docs/best.md): each setting is run on the MOT17 val-half
# detections with BoT-SORT's GMC files and on MOT15 train with SORT's detections, and scored with
# `kestrel eval` (TrackEval-exact). One line per setting: the settings, then HOTA / IDF1 / MOTA / IDSW on
# each split. ByteTrack's, OC-SORT's and BoT-SORT's own rows first, for the comparison.
#
#   scripts/sweep_best.sh [KESTREL_BINARY] > sweep.txt
#   SETTINGS="oru=false ocr_thresh=0" scripts/sweep_best.sh    # one setting only (';' separates several)
#
# Needs ../shared/data (MOT17/val_half, MOT15/train, reference/botsort_gmc/MOT17_ablation).
set -euo pipefail
cd "$(dirname "$0")/.."
K="${1:-${CARGO_TARGET_DIR:-target}/release/kestrel}"
DATA="${KESTREL_DATA:-../shared/data}"
GMC="$DATA/reference/botsort_gmc/MOT17_ablation"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT

# The COMBINED HOTA, IDF1, MOTA and IDSW of a result folder.
score() { # benchmark gt results
  "$K" eval --benchmark "$1" --gt "$2" --results "$3" --quiet --json "$TMP/s.json" >/dev/null
  python3 - "$TMP/s.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))["COMBINED"]
h = c["HOTA"]["HOTA"]; h = sum(h) / len(h) if isinstance(h, list) else h
print(f'{100*h:.3f} {100*c["Identity"]["IDF1"]:.3f} {100*c["CLEAR"]["MOTA"]:.3f} {c["CLEAR"]["IDSW"]}', end="")
PY
}

# run NAME TRACKER [SETTINGS...]: one line "NAME | val-half H I M S | MOT15 H I M S".
run() {
  local name="$1" tracker="$2"; shift 2
  local sets=() gmc=()
  for s in "$@"; do sets+=(--set "$s"); done
  case "$tracker" in botsort|best) gmc=(--gmc-dir "$GMC") ;; esac
  rm -rf "$TMP/v" "$TMP/m"
  "$K" track --tracker "$tracker" --mot-dir "$DATA/MOT17/val_half" --out-dir "$TMP/v" "${gmc[@]}" \
    "${sets[@]}" >/dev/null 2>&1
  # MOT15 has no GMC files: the same settings without camera motion.
  "$K" track --tracker "$tracker" --mot-dir "$DATA/MOT15/train" --det-name sort_frcnn_det.txt \
    --out-dir "$TMP/m" "${sets[@]}" >/dev/null 2>&1
  printf '%-60s | val-half ' "$name"
  score MOT17 "$DATA/MOT17/val_half" "$TMP/v"
  printf ' | MOT15 '
  score MOT15 "$DATA/MOT15/train" "$TMP/m"
  echo
}

K_RUN_ONLY="${SETTINGS:-}"
if [ -n "$K_RUN_ONLY" ]; then
  IFS=';' read -ra LINES <<<"$K_RUN_ONLY"
  for l in "${LINES[@]}"; do
    # shellcheck disable=SC2086
    run "best $l" best $l
  done
  exit 0
fi

run "bytetrack (defaults)" bytetrack
run "ocsort (defaults)" ocsort
run "botsort (defaults; GMC files on val-half)" botsort

# `best` with every setting tried, in the order tried. V1 = the settings the first four rounds had as
# defaults and that round 5 changed (no NSA, no NSA floor, unconfirmed tracks reported as BoT-SORT
# does); it is passed to every run of those rounds, so that their lines keep the figures they had, and
# left out of the names. BOT = BoT-SORT's own settings (ORU, OCR, height modulation off: identical rows to botsort); the
# first rounds start from the first draft's defaults (OCR 0.7, match_thresh 0.8, no height modulation).
V1="nsa=0 nsa_floor=0 report_unconfirmed=true"
BOT="oru=false ocr_thresh=0 height_modulated=false match_thresh=0.8"
D0="ocr_thresh=0.7 height_modulated=false match_thresh=0.8"
H="ocr_thresh=0 height_modulated=false match_thresh=0.8"
# shellcheck disable=SC2086
run "best $BOT (= botsort)" best $V1 $BOT
# shellcheck disable=SC2086
for s in "oru=false" "" "report_unconfirmed=false"; do run "best $D0 $s" best $V1 $D0 $s; done
# shellcheck disable=SC2086
run "best $H (ORU only)" best $V1 $H
for s in track_buffer=60 track_buffer=90 new_track_thresh=0.6 new_track_thresh=0.8 track_high_thresh=0.5 \
  track_high_thresh=0.65 match_thresh=0.7 match_thresh=0.9 second_match_thresh=0.4 second_match_thresh=0.6 \
  unconfirmed_match_thresh=0.8 unconfirmed_match_thresh=0.6 fuse_score=false ocr_thresh=0.5 ocr_thresh=0.4 \
  iou_buffer=0.1 iou_buffer=0.2 iou_buffer=0.3 height_modulated=true "iou_buffer=0.2 match_thresh=0.9" \
  "height_modulated=true match_thresh=0.7" "iou_buffer=0.1 height_modulated=true" "nsa=1"; do
  # shellcheck disable=SC2086
  run "best $H $s" best $V1 $H $s
done
HM="ocr_thresh=0 height_modulated=true match_thresh=0.8"
for s in track_high_thresh=0.65 match_thresh=0.75 new_track_thresh=0.75 track_buffer=60 \
  unconfirmed_match_thresh=0.8 oru=false ocr_thresh=0.7 ocr_thresh=0.5 fuse_score=false match_thresh=0.85 \
  inertia=0.2; do
  # shellcheck disable=SC2086
  run "best $HM $s" best $V1 $HM $s
done
# Round 4, from the second defaults (height-modulated IoU, match_thresh 0.75, ORU, no OCR; V1).
# shellcheck disable=SC2086
run "best (second defaults: V1)" best $V1
for s in track_high_thresh=0.65 track_high_thresh=0.55 track_high_thresh=0.62 new_track_thresh=0.65 \
  new_track_thresh=0.72 unconfirmed_match_thresh=0.75 unconfirmed_match_thresh=0.65 track_buffer=20 \
  track_buffer=45 second_match_thresh=0.6 second_match_thresh=0.7 track_low_thresh=0.2 ocr_thresh=0.3 \
  iou_buffer=0.05 min_box_area=100 report_unconfirmed=false fuse_score=false \
  "fuse_score=false match_thresh=0.7" match_thresh=0.77 match_thresh=0.73 nsa=1 nsa=0.9 nsa=0.8 nsa=0.7 \
  nsa=0.5 "nsa=0.8 match_thresh=0.8" "nsa=0.5 match_thresh=0.7" inertia=0.2 inertia=0.1 inertia=0.05 \
  "inertia=0.2 match_thresh=0.7" oru=false height_modulated=false ocr_thresh=0.7; do
  # shellcheck disable=SC2086
  run "best $s" best $V1 $s
done
# Round 5: NSA with a floor on its scale (nsa_floor), alone and with report_unconfirmed=false, a grid
# around the chosen point; then the chosen defaults (nsa 0.9, nsa_floor 0.25, report_unconfirmed false)
# and each of them undone.
for s in "nsa=1 nsa_floor=0.1" "nsa=1 nsa_floor=0.2" "nsa=1 nsa_floor=0.25" "nsa=1 nsa_floor=0.3" \
  "nsa=1 nsa_floor=0.5" "nsa=0.9 nsa_floor=0.2" "nsa=0.9 nsa_floor=0.24" "nsa=0.9 nsa_floor=0.25" \
  "nsa=0.9 nsa_floor=0.28" "nsa=0.85 nsa_floor=0.25" "nsa=0.8 nsa_floor=0.25"; do
  # shellcheck disable=SC2086
  run "best $s" best $V1 $s
done
for s in "nsa=0.9 nsa_floor=0.15" "nsa=0.9 nsa_floor=0.2" "nsa=0.9 nsa_floor=0.21" "nsa=0.9 nsa_floor=0.22" \
  "nsa=0.85 nsa_floor=0.22" "nsa=0.95 nsa_floor=0.22" "nsa=0.85 nsa_floor=0.25" "nsa=0.9 nsa_floor=0.3" \
  "nsa=1 nsa_floor=0.2"; do
  # shellcheck disable=SC2086
  run "best $s report_unconfirmed=false" best $V1 $s report_unconfirmed=false
done
# From here on the chosen defaults.
run "best (defaults)" best
for s in report_unconfirmed=true nsa=0 nsa_floor=0 "nsa=0 report_unconfirmed=true" match_thresh=0.73 \
  match_thresh=0.77 new_track_thresh=0.72 track_buffer=45 iou_buffer=0.05 oru=false height_modulated=false; do
  # shellcheck disable=SC2086
  run "best $s" best $s
done
