#!/usr/bin/env python3
"""Track people in a video with kestrel from Python and draw the tracks with supervision's annotators.

    python examples/python/track_video.py [--video ../shared/data/video/vtest_h264.mp4]
        [--dets ../shared/data/reference/vtest_features/vtest795_dets.txt] [--out tracks.mp4]
        [--tracker bytetrack]

Detections come from a MOTChallenge detection file (frame, -1, x, y, w, h, score, ...; frames numbered from
1), here YOLOX-Nano's person boxes on the whole vtest video; any Python detector's (N, 4) boxes and scores
go to ``update`` the same way. Each frame's tracks are drawn with their ids and written to ``--out``.
Needs supervision and OpenCV (``pip install supervision opencv-python``).
"""

import argparse
import os
from pathlib import Path

import numpy as np
import supervision as sv

import kestrel

# The shared data: $KESTREL_SHARED_DATA, else ../shared/data beside the repository (as the tests).
DATA = Path(os.environ.get("KESTREL_SHARED_DATA", Path(__file__).resolve().parents[2].parent / "shared" / "data"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", type=Path, default=DATA / "video/vtest_h264.mp4")
    ap.add_argument("--dets", type=Path, default=DATA / "reference/vtest_features/vtest795_dets.txt")
    ap.add_argument("--out", type=Path, default=Path("tracks.mp4"))
    ap.add_argument("--tracker", default="bytetrack", choices=["sort", "bytetrack", "ocsort", "centertrack"])
    a = ap.parse_args()

    det = np.loadtxt(a.dets, delimiter=",", ndmin=2)
    by_frame = {int(f): det[det[:, 0] == f] for f in np.unique(det[:, 0])}
    tracker = kestrel.Tracker(a.tracker)
    # Colours by track id, so an identity keeps its colour.
    by_track = sv.ColorLookup.TRACK
    boxes, labels = sv.BoxAnnotator(color_lookup=by_track), sv.LabelAnnotator(color_lookup=by_track)
    info = sv.VideoInfo.from_video_path(str(a.video))
    n_tracks, ids = 0, set()
    with sv.VideoSink(str(a.out), info) as sink:
        for k, frame in enumerate(sv.get_video_frames_generator(str(a.video)), start=1):
            r = by_frame.get(k, np.zeros((0, 7)))
            xyxy = np.stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]], axis=1)
            rows = tracker.update(xyxy, r[:, 6])
            tracks = sv.Detections(xyxy=rows[:, :4], confidence=rows[:, 5], tracker_id=rows[:, 4].astype(int))
            frame = boxes.annotate(frame.copy(), tracks)
            frame = labels.annotate(frame, tracks, labels=[f"#{i}" for i in tracks.tracker_id])
            sink.write_frame(frame)
            n_tracks += len(rows)
            ids.update(tracks.tracker_id.tolist())
    print(f"{k} frames, {n_tracks} track boxes, {len(ids)} identities -> {a.out}")


if __name__ == "__main__":
    main()
