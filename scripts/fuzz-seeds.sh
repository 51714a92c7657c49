#!/usr/bin/env bash
# Builds the fuzz seed corpus fuzz/corpus/<target>/ (not committed: it holds excerpts of the shared data)
# from three sources:
#   - fuzz/seeds/<target>/: hand-made seeds, committed;
#   - tests/fixtures/malformed/: the malformed-file corpus, each file to the targets of its reader;
#   - ../shared/data (or $KESTREL_DATA): the first lines of real files, small frames scaled down with
#     ffmpeg. Skipped, with a note, where the data is absent.
# Files already in the corpus (inputs libFuzzer found) are kept; seeds are named by content hash.
set -euo pipefail
cd "$(dirname "$0")/.."

data=${KESTREL_DATA:-../shared/data}
out=fuzz/corpus
mal=tests/fixtures/malformed
lines=${FUZZ_SEED_LINES:-12}

# put TARGET FILE: copies FILE into TARGET's corpus under its content hash.
put() {
  local dir="$out/$1"
  mkdir -p "$dir"
  local h
  h=$(sha1sum "$2" | cut -c1-16)
  cp "$2" "$dir/seed-$h"
}

# head_of TARGET FILE...: the first $lines lines of each FILE.
head_of() {
  local t=$1
  shift
  local tmp
  tmp=$(mktemp)
  for f in "$@"; do
    [ -f "$f" ] || continue
    head -n "$lines" "$f" > "$tmp"
    put "$t" "$tmp"
  done
  rm -f "$tmp"
}

for t in $(cd fuzz/fuzz_targets && ls ./*.rs | sed 's|^\./||; s|\.rs$||'); do
  mkdir -p "$out/$t"
  if [ -d "fuzz/seeds/$t" ]; then
    for f in fuzz/seeds/"$t"/*; do put "$t" "$f"; done
  fi
done

# The malformed fixtures, by the reader they are for.
for f in "$mal"/*; do
  case "$(basename "$f")" in
    mot_*|det_*|results_*) for t in mot_gt mot_results mot_det; do put "$t" "$f"; done ;;
    seqinfo_*) put seqinfo "$f" ;;
    seqmap_*) put seqmap_mot "$f" ;;
    kitti_seqmap_*) put seqmap_kitti "$f" ;;
    kitti_detection_*) put kitti_detections "$f" ;;
    kitti_*) put kitti_labels "$f" ;;
    otb_*) put otb "$f" ;;
    jsonl_*) put jsonl "$f" ;;
    toml_*) put toml_config "$f" ;;
    points_*) put points_csv "$f" ;;
    jpeg_*) put jpeg "$f"; put frames "$f" ;;
    png_*|bmp_*|image_*) put frames "$f" ;;
    names_*) put class_names "$f" ;;
    npy_*) put npy "$f" ;;
    *) echo "note: $f: no target for this fixture" >&2 ;;
  esac
done

if [ ! -d "$data" ]; then
  echo "note: $data absent: seeds from the shared data skipped" >&2
else
  shopt -s nullglob
  head_of mot_gt "$data"/MOT17/train/MOT17-02-FRCNN/gt/gt.txt "$data"/MOT15/train/TUD-Campus/gt/gt.txt \
    "$data"/MOT20/train/MOT20-01/gt/gt.txt "$data"/MOT16/train/MOT16-09/gt/gt.txt
  head_of mot_results "$data"/reference/trackers/MOT17-val_half/bytetrack_original/MOT17-02-FRCNN.txt \
    "$data"/reference/trackers/MOT15-train/sort_original/TUD-Campus.txt \
    "$data"/reference/trackers/MOT17-train/Lif_T/*02*.txt
  head_of mot_det "$data"/MOT17/val_half/MOT17-02-FRCNN/det/det.txt "$data"/MOT15/train/TUD-Campus/det/det.txt \
    "$data"/MOT15/train/TUD-Campus/det/sort_frcnn_det.txt "$data"/reference/yolox_vtest/vtest_dets.txt
  for f in "$data"/MOT17/train/MOT17-02-FRCNN/seqinfo.ini "$data"/MOT15/train/TUD-Campus/seqinfo.ini \
    "$data"/MOT20/train/MOT20-01/seqinfo.ini; do
    [ -f "$f" ] && put seqinfo "$f"
  done
  [ -f "$data"/KITTI/tracking/evaluate_tracking.seqmap.val ] &&
    put seqmap_kitti "$data"/KITTI/tracking/evaluate_tracking.seqmap.val
  head_of kitti_labels "$data"/KITTI/tracking/training/label_02/0000.txt \
    "$data"/KITTI/tracking/training/label_02/0001.txt \
    "$data"/reference/trackers/KITTI-val/centertrack_tracker_original/Car/0001.txt
  head_of kitti_detections "$data"/KITTI/tracking/detections/pointrcnn_Car_val/0001.txt \
    "$data"/KITTI/tracking/detections/pointrcnn_Pedestrian_val/0001.txt
  head_of otb "$data"/OTB/BlurCar2/groundtruth_rect.txt
  head_of class_names "$data"/models/coco80_classes.txt
  # Start points for `kestrel flow`: the x,y columns of OpenCV's reference tracks.
  tmp=$(mktemp)
  if [ -f "$data"/reference/opencv_lk/pair_001.csv ]; then
    head -n "$lines" "$data"/reference/opencv_lk/pair_001.csv | cut -d, -f1,2 > "$tmp"
    put points_csv "$tmp"
  fi
  # Frames, scaled down so that a seed stays small: JPEG 4:2:0, 4:4:4 and gray, PNG, BMP.
  frame="$data"/MOT17/mini/MOT17-02-FRCNN/img1/$(ls "$data"/MOT17/mini/MOT17-02-FRCNN/img1 2>/dev/null | head -1)
  if command -v ffmpeg >/dev/null && [ -f "$frame" ]; then
    for spec in "jpg yuvj420p" "jpg yuvj444p" "jpg gray" "png rgb24" "png gray" "bmp bgr24"; do
      set -- $spec
      ffmpeg -loglevel error -y -i "$frame" -vf scale=40:24 -pix_fmt "$2" "$tmp.$1"
      case $1 in
        jpg) put jpeg "$tmp.$1"; put frames "$tmp.$1" ;;
        *) put frames "$tmp.$1" ;;
      esac
      rm -f "$tmp.$1"
    done
  else
    echo "note: ffmpeg or $frame absent: no frame seeds from the shared data" >&2
  fi
  rm -f "$tmp"
fi

for t in $(ls "$out"); do
  printf '%-18s %5d seeds\n' "$t" "$(ls "$out/$t" | wc -l)"
done
