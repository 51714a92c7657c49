#!/usr/bin/env python3
"""Detector inference speed: onnxruntime's Python package vs `kestrel bench detect`, side by side.

Times `session.run` of an ONNX detector on every frame of a folder with onnxruntime (one intra-op and one
inter-op thread, sequential execution, full graph optimisation: the settings of the reference scripts), then,
with --kestrel, runs `kestrel bench detect` on the same frames with the same thread count for the tract backend
and (when ORT_DYLIB_PATH is set and the binary has the `ort` feature) the ort backend, and prints the median
inference times and their ratios to onnxruntime. onnxruntime is timed again at the end and the faster of its
two medians is used, so background load on a shared machine does not flatter kestrel.

Needs numpy and onnxruntime; frames are decoded with OpenCV or Pillow when one is installed (inference time
does not depend on pixel values, so without either a grey tensor is timed instead).

    python scripts/bench_onnxruntime.py --model ../shared/data/models/yolox_nano.onnx \
        --frames ../shared/data/video/vtest_frames --kestrel target/release/kestrel --json bench.json
"""

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import onnxruntime as ort


def load_bgr(path):
    try:
        import cv2  # noqa: PLC0415

        return cv2.imread(path, cv2.IMREAD_COLOR)
    except ImportError:
        pass
    try:
        from PIL import Image  # noqa: PLC0415

        return np.asarray(Image.open(path).convert("RGB"))[:, :, ::-1].copy()
    except ImportError:
        return None


def resize(img, w, h):
    try:
        import cv2  # noqa: PLC0415

        return cv2.resize(img, (w, h), interpolation=cv2.INTER_LINEAR)
    except ImportError:
        from PIL import Image  # noqa: PLC0415

        return np.asarray(Image.fromarray(img).resize((w, h), Image.BILINEAR))


def preprocess(img, arch, w, h):
    """The architecture's input tensor (see docs/detect.md); a grey tensor when no decoder is installed."""
    if img is None:
        return np.full((1, 3, h, w), 114.0, np.float32)
    if arch == "fastestdet":
        x = resize(img, w, h).astype(np.float32) / 255.0
    else:
        r = min(h / img.shape[0], w / img.shape[1])
        nw, nh = int(img.shape[1] * r), int(img.shape[0] * r)
        canvas = np.full((h, w, 3), 114, np.uint8)
        canvas[:nh, :nw] = resize(img, nw, nh)
        x = canvas.astype(np.float32)
        if arch in ("yolov5", "yolov8"):
            x = x[:, :, ::-1] / 255.0
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None], dtype=np.float32)


def bench_ort(model, files, arch, threads, warmup):
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    sess = ort.InferenceSession(model, so, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0]
    h, w = inp.shape[2], inp.shape[3]
    times = []
    for f in files:
        x = preprocess(load_bgr(f), arch, w, h)
        t = time.perf_counter()
        sess.run(None, {inp.name: x})
        times.append((time.perf_counter() - t) * 1e3)
    t = np.array(times[warmup:])
    return {"median": float(np.median(t)), "min": float(t.min()), "p95": float(np.percentile(t, 95)),
            "frames": len(t)}


def bench_kestrel(binary, backend, args):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "k.json")
        cmd = [binary, "bench", "detect", "--model", args.model, "--arch", args.arch, "--frames",
               args.frames, "--threads", str(args.threads), "--backend", backend, "--json", out,
               "--warmup", str(args.warmup)]
        if args.limit:
            cmd += ["--limit", str(args.limit)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            print(f"kestrel ({backend}) failed: {r.stderr.strip()}", file=sys.stderr)
            return None
        sys.stderr.write(r.stderr)
        with open(out) as fh:
            return json.load(fh)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True, help="ONNX detector")
    ap.add_argument("--frames", required=True, help="folder of images")
    ap.add_argument("--arch", default="yolox", help="yolox, yolov5, yolov8 or fastestdet (preprocessing)")
    ap.add_argument("--threads", type=int, default=1, help="intra-op threads for both")
    ap.add_argument("--warmup", type=int, default=3, help="untimed first frames")
    ap.add_argument("--limit", type=int, help="use at most this many frames")
    ap.add_argument("--kestrel", help="kestrel binary to compare with (tract, and ort when available)")
    ap.add_argument("--kestrel-ort", help="kestrel binary built with --features ort (default: --kestrel)")
    ap.add_argument("--json", help="write all figures here")
    args = ap.parse_args()
    files = sorted(f for e in ("jpg", "jpeg", "png", "bmp") for f in glob.glob(os.path.join(args.frames, "*." + e)))
    if args.limit:
        files = files[: args.limit]
    if len(files) <= args.warmup:
        sys.exit(f"{args.frames}: need more than {args.warmup} images")
    first = bench_ort(args.model, files, args.arch, args.threads, args.warmup)
    result = {"onnxruntime_version": ort.__version__, "threads": args.threads, "frames": first["frames"]}
    kestrel = {}
    if args.kestrel:
        kestrel["tract"] = bench_kestrel(args.kestrel, "tract", args)
    if (args.kestrel or args.kestrel_ort) and os.environ.get("ORT_DYLIB_PATH"):
        kestrel["ort"] = bench_kestrel(args.kestrel_ort or args.kestrel, "ort", args)
    if args.kestrel:
        kestrel["tract_again"] = bench_kestrel(args.kestrel, "tract", args)
    second = bench_ort(args.model, files, args.arch, args.threads, args.warmup)
    best = min(first["median"], second["median"])
    best_min = min(first["min"], second["min"])
    result["onnxruntime_python"] = {"median_ms": best, "min_ms": best_min, "runs": [first, second]}
    print(f"onnxruntime {ort.__version__} (Python), {args.threads} thread(s): median inference "
          f"{best:.3f} ms (runs: {first['median']:.3f}, {second['median']:.3f}; p95 {first['p95']:.3f}; "
          f"fastest frame {best_min:.3f} ms)")
    for backend, k in kestrel.items():
        if k is None:
            continue
        ratio = k["inference_ms"] / best
        kmin = k.get("min", {}).get("inference_ms", float("nan"))
        result[f"kestrel_{backend}"] = {"median_ms": k["inference_ms"], "ratio": ratio, "min_ms": kmin,
                                        "min_ratio": kmin / best_min, "bench": k}
        print(f"kestrel {backend:<11}: median inference {k['inference_ms']:.3f} ms  ratio {ratio:.3f}x  "
              f"(fastest frame {kmin:.3f} ms, ratio {kmin / best_min:.3f}x; "
              f"preprocess {k['preprocess_ms']:.3f} ms, postprocess {k['postprocess_ms']:.3f} ms)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
            fh.write("\n")


if __name__ == "__main__":
    main()
