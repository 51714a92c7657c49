//! The JPEG decoder against an independent libjpeg-turbo: Pillow (pinned in `.ci/requirements.txt`), run in
//! the same test through `$KESTREL_PYTHON`, decodes every file with its defaults (the accurate integer IDCT,
//! fancy upsampling, libjpeg's colour conversion: what OpenCV's `imread` returns too) and kestrel's frame
//! loader must return the same pixels, sample for sample.
//!
//! The files: Pillow's own encodes (4:4:4, 4:2:2, 4:2:0, grayscale, qualities 50 / 95 / 100, restart
//! markers every 1-3 MCUs or every MCU row, optimised Huffman tables, an Adobe RGB file) at sizes from 1x1
//! to 101x67, most of them not multiples of the MCU; the layouts Pillow's encoder cannot write (4:4:0,
//! 4:1:1, 4:1:0, 3x1 and 1x4 luma, chroma sampled above luma, different factors for Cb and Cr,
//! non-interleaved scans, the colour-space markers and component ids libjpeg reads), from a minimal
//! baseline encoder in the script; and real frames of the shared data (vtest, OTB BlurCar2, MOT17/mini).
//! Progressive and CMYK files are left by the exact decoder to the `image` crate: for those only the size
//! is checked, and the differing samples are printed.

use crate::common;

use std::process::Command;

const SCRIPT: &str = r#"import json, os, sys
import numpy as np
from PIL import Image

# --- A minimal baseline JPEG encoder, for the layouts Pillow cannot write (any sampling factors,
# non-interleaved scans, chosen markers and component ids). Pillow decodes what it writes.
ZZ = sorted(((x, y) for y in range(8) for x in range(8)),
            key=lambda p: (p[0] + p[1], p[0] if (p[0] + p[1]) % 2 == 0 else p[1]))
ZZ = [y * 8 + x for (x, y) in ZZ]
C = np.array([[(np.sqrt(0.125) if u == 0 else 0.5) * np.cos((2 * x + 1) * u * np.pi / 16)
               for x in range(8)] for u in range(8)])
DC_COUNTS = [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0]
AC_COUNTS = [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 125]
DC_VALS = list(range(12))
RS = sorted(((r << 4) | s for r in range(16) for s in range(1, 11)), key=lambda v: ((v >> 4) + (v & 15), v))
AC_VALS = [RS[0], 0x00] + RS[1:40] + [0xF0] + RS[40:]
QT = [np.full(64, 1), np.array([16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55, 14, 13, 16,
      24, 40, 57, 69, 56, 14, 17, 22, 29, 51, 87, 80, 62, 18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64,
      81, 104, 113, 92, 49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99])]

def codes(counts, vals):
    out, code, k = {}, 0, 0
    for n, c in enumerate(counts, 1):
        for _ in range(c):
            out[vals[k]] = (code, n)
            code += 1
            k += 1
        code <<= 1
    return out

DC, AC = codes(DC_COUNTS, DC_VALS), codes(AC_COUNTS, AC_VALS)

class Bits:
    def __init__(self):
        self.out, self.acc, self.n = bytearray(), 0, 0
    def put(self, v, n):
        for i in range(n - 1, -1, -1):
            self.acc = (self.acc << 1) | ((v >> i) & 1)
            self.n += 1
            if self.n == 8:
                self.out.append(self.acc)
                if self.acc == 0xFF:
                    self.out.append(0)
                self.acc, self.n = 0, 0
    def flush(self):
        while self.n:
            self.put(1, 1)

def block(bits, coef, pred):
    diff = int(coef[0]) - pred
    s = abs(diff).bit_length()
    bits.put(*DC[s])
    bits.put(diff if diff >= 0 else diff + (1 << s) - 1, s)
    run = 0
    for k in range(1, 64):
        v = int(coef[ZZ[k]])
        if v == 0:
            run += 1
            continue
        while run > 15:
            bits.put(*AC[0xF0])
            run -= 16
        s = abs(v).bit_length()
        bits.put(*AC[(run << 4) | s])
        bits.put(v if v >= 0 else v + (1 << s) - 1, s)
        run = 0
    if run:
        bits.put(*AC[0x00])
    return int(coef[0])

def seg(marker, body):
    return bytes([0xFF, marker]) + (len(body) + 2).to_bytes(2, "big") + body

def encode(planes, comps, w, h, scans, restart=0, jfif=True, adobe=None):
    """planes: full-size float arrays, one per component; comps: (id, h, v, tq)."""
    hmax, vmax = max(c[1] for c in comps), max(c[2] for c in comps)
    mcux, mcuy = -(-w // (8 * hmax)), -(-h // (8 * vmax))
    coefs = []
    for p, (cid, ch, cv, tq) in zip(planes, comps):
        fx, fy = hmax // ch, vmax // cv
        bw, bh = mcux * ch * 8, mcuy * cv * 8
        pad = np.pad(p, ((0, bh * fy - h), (0, bw * fx - w)), mode="edge")
        d = pad.reshape(bh, fy, bw, fx).mean(axis=(1, 3))
        dw, dh = -(-w * ch // hmax), -(-h * cv // vmax)
        d[:, dw:] = d[:, dw - 1:dw]  # the encoder's edge replication past the real size
        d[dh:, :] = d[dh - 1:dh, :]
        blocks = np.zeros((bh // 8, bw // 8, 64), dtype=np.int64)
        for by in range(bh // 8):
            for bx in range(bw // 8):
                f = d[by * 8:by * 8 + 8, bx * 8:bx * 8 + 8] - 128
                blocks[by, bx] = np.round((C @ f @ C.T).reshape(64) / QT[tq])
        coefs.append((blocks, dw, dh))
    out = bytearray(b"\xFF\xD8")
    if jfif:
        out += seg(0xE0, b"JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00")
    if adobe is not None:
        out += seg(0xEE, b"Adobe\x00\x64\x00\x00\x00\x00" + bytes([adobe]))
    for t in sorted({c[3] for c in comps}):
        out += seg(0xDB, bytes([t]) + bytes(int(QT[t][ZZ[k]]) for k in range(64)))
    out += seg(0xC0, bytes([8]) + h.to_bytes(2, "big") + w.to_bytes(2, "big") + bytes([len(comps)])
               + b"".join(bytes([c[0], (c[1] << 4) | c[2], c[3]]) for c in comps))
    out += seg(0xC4, bytes([0x00]) + bytes(DC_COUNTS) + bytes(DC_VALS)
               + bytes([0x10]) + bytes(AC_COUNTS) + bytes(AC_VALS))
    if restart:
        out += seg(0xDD, restart.to_bytes(2, "big"))
    for scan in scans:
        out += seg(0xDA, bytes([len(scan)]) + b"".join(bytes([comps[i][0], 0]) for i in scan) + b"\x00\x3F\x00")
        bits, preds, units, rst = Bits(), [0] * len(comps), [], 0
        if len(scan) == 1:
            i = scan[0]
            blocks, dw, dh = coefs[i]
            units = [[(i, by, bx)] for by in range(-(-dh // 8)) for bx in range(-(-dw // 8))]
        else:
            for my in range(mcuy):
                for mx in range(mcux):
                    units.append([(i, my * comps[i][2] + yy, mx * comps[i][1] + xx)
                                  for i in scan for yy in range(comps[i][2]) for xx in range(comps[i][1])])
        for u, unit in enumerate(units):
            if restart and u and u % restart == 0:
                bits.flush()
                bits.out += bytes([0xFF, 0xD0 + rst % 8])
                rst += 1
                preds = [0] * len(comps)
            for (i, by, bx) in unit:
                preds[i] = block(bits, coefs[i][0][by, bx], preds[i])
        bits.flush()
        out += bits.out
    return bytes(out + b"\xFF\xD9")

def pattern(w, h, seed):
    """Smooth gradients, a sine, a hard checkerboard and per-channel noise: every frequency, saturated
    colours (colour conversion clamps) and edges the IDCT range limit clips."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    r = 128 + 127 * np.sin(x / 3.1 + y / 7.3)
    g = 255 * (x + y) / max(1, w + h - 2)
    b = np.where((x // 5 + y // 4) % 2 == 0, 250.0, 5.0)
    return np.clip(np.stack([r, g, b]) + rng.normal(0, 25, (3, h, w)), 0, 255)

def ycc(rgb):
    r, g, b = rgb
    return [0.299 * r + 0.587 * g + 0.114 * b, 128 - 0.168736 * r - 0.331264 * g + 0.5 * b,
            128 + 0.5 * r - 0.418688 * g - 0.081312 * b]

out, real = sys.argv[1], sys.argv[2:]
cases = []

def decoded(name, path, exact):
    # Pillow's default decode: libjpeg-turbo's islow IDCT, fancy upsampling, its colour conversion.
    with Image.open(path) as im:
        raw = im.convert("RGB").tobytes()
        w, h = im.size
    with open(os.path.join(out, name + ".rgb"), "wb") as f:
        f.write(raw)
    cases.append({"name": name, "path": path, "width": w, "height": h, "exact": exact})

def pillow(name, img, exact=True, **opts):
    path = os.path.join(out, name + ".jpg")
    img.save(path, "JPEG", **opts)
    decoded(name, path, exact)

def ours(name, data):
    path = os.path.join(out, name + ".jpg")
    with open(path, "wb") as f:
        f.write(data)
    decoded(name, path, True)

# Pillow's encoder (libjpeg-turbo): its sampling options, gray, restart markers, optimised Huffman
# tables, an RGB (Adobe transform 0) file, and the variants the exact decoder hands to the `image` crate.
for (w, h) in [(1, 1), (2, 2), (3, 5), (8, 8), (9, 7), (16, 16), (17, 13), (23, 31), (33, 17), (64, 48),
               (101, 67)]:
    rgb = pattern(w, h, w * 1000 + h)
    img = Image.fromarray(rgb.transpose(1, 2, 0).astype(np.uint8), "RGB")
    for q in (50, 95, 100):
        for sub, tag in ((0, "444"), (1, "422"), (2, "420")):
            pillow(f"pil_{w}x{h}_{tag}_q{q}", img, quality=q, subsampling=sub)
        pillow(f"pil_{w}x{h}_gray_q{q}", img.convert("L"), quality=q)
    pillow(f"pil_{w}x{h}_420_optimize", img, quality=90, subsampling=2, optimize=True)
    pillow(f"pil_{w}x{h}_444_rgb", img, quality=90, subsampling=0, keep_rgb=True)
    pillow(f"pil_{w}x{h}_420_rst1", img, quality=90, subsampling=2, restart_marker_blocks=1)
    pillow(f"pil_{w}x{h}_422_rst3", img, quality=90, subsampling=1, restart_marker_blocks=3)
    pillow(f"pil_{w}x{h}_444_rstrow", img, quality=90, subsampling=0, restart_marker_rows=1)
    pillow(f"pil_{w}x{h}_gray_rst2", img.convert("L"), quality=90, restart_marker_blocks=2)
    pillow(f"pil_{w}x{h}_420_progressive", img, exact=False, quality=90, subsampling=2, progressive=True)
    pillow(f"pil_{w}x{h}_cmyk", img.convert("CMYK"), exact=False, quality=90)

# The test's own encoder: layouts Pillow cannot write, decoded by Pillow.
layouts = {
    "440": [(1, 1, 2, 1), (2, 1, 1, 1), (3, 1, 1, 1)],
    "411": [(1, 4, 1, 1), (2, 1, 1, 1), (3, 1, 1, 1)],
    "410": [(1, 4, 2, 1), (2, 1, 1, 1), (3, 1, 1, 1)],
    "h3v1": [(1, 3, 1, 1), (2, 1, 1, 1), (3, 1, 1, 1)],
    "h1v4": [(1, 1, 4, 1), (2, 1, 1, 1), (3, 1, 1, 1)],
    "cb420_cr440": [(1, 2, 2, 1), (2, 1, 1, 1), (3, 2, 1, 1)],
    "chroma_above_luma": [(1, 1, 1, 1), (2, 2, 2, 1), (3, 2, 2, 1)],
    "y_cb_2x2_cr_1x1": [(1, 2, 2, 0), (2, 2, 2, 1), (3, 1, 1, 1)],
}
c420 = [(1, 2, 2, 1), (2, 1, 1, 1), (3, 1, 1, 1)]
c444 = [(1, 1, 1, 0), (2, 1, 1, 0), (3, 1, 1, 0)]
for (w, h) in [(1, 1), (2, 3), (3, 2), (9, 17), (37, 29), (70, 45)]:
    rgb = pattern(w, h, w * 7 + h)
    planes = ycc(rgb)
    for name, comps in layouts.items():
        ours(f"enc_{w}x{h}_{name}", encode(planes, comps, w, h, [[0, 1, 2]]))
        ours(f"enc_{w}x{h}_{name}_rst2", encode(planes, comps, w, h, [[0, 1, 2]], restart=2))
    # Non-interleaved scans (one component each, restart intervals counted in blocks).
    ours(f"enc_{w}x{h}_420_3scans", encode(planes, c420, w, h, [[0], [1], [2]]))
    ours(f"enc_{w}x{h}_420_3scans_rst3", encode(planes, c420, w, h, [[0], [1], [2]], restart=3))
    ours(f"enc_{w}x{h}_420_2scans", encode(planes, c420, w, h, [[0], [1, 2]]))
    # How libjpeg decides the colour space of 3 components: JFIF first, then Adobe, then the ids.
    ours(f"enc_{w}x{h}_jfif_and_adobe0", encode(planes, c444, w, h, [[0, 1, 2]], adobe=0))
    ours(f"enc_{w}x{h}_adobe1", encode(planes, c444, w, h, [[0, 1, 2]], jfif=False, adobe=1))
    rgbc = [(ord("R"), 1, 1, 0), (ord("G"), 1, 1, 0), (ord("B"), 1, 1, 0)]
    ours(f"enc_{w}x{h}_ids_rgb", encode(list(rgb), rgbc, w, h, [[0, 1, 2]], jfif=False))
    rgx = [(ord("R"), 1, 1, 0), (ord("G"), 1, 1, 0), (ord("X"), 1, 1, 0)]
    ours(f"enc_{w}x{h}_ids_rgx", encode(list(rgb), rgx, w, h, [[0, 1, 2]], jfif=False))
    ours(f"enc_{w}x{h}_ids_123", encode(planes, c444, w, h, [[0, 1, 2]], jfif=False))
    ours(f"enc_{w}x{h}_gray_2x2", encode(planes[:1], [(1, 2, 2, 0)], w, h, [[0]]))
    ours(f"enc_{w}x{h}_gray_rst1", encode(planes[:1], [(1, 1, 1, 1)], w, h, [[0]], restart=1))

for k, p in enumerate(real):
    decoded(f"real_{k}", p, True)
with open(os.path.join(out, "cases.json"), "w") as f:
    json.dump(cases, f)
"#;

#[derive(serde::Deserialize)]
struct Case {
    name: String,
    path: String,
    width: u32,
    height: u32,
    exact: bool,
}

/// Real frames: a few of each source (vtest 768x576, BlurCar2 640x480, MOT17/mini 1920x1080 and 640x480).
fn real_frames(data: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for k in [1, 50, 100] {
        out.push(data.join(format!("video/vtest_frames/{k:06}.jpg")));
    }
    for k in [1, 100, 200] {
        out.push(data.join(format!("OTB/BlurCar2/img/{k:04}.jpg")));
    }
    for seq in ["02", "04", "05", "09", "10", "11", "13"] {
        out.push(data.join(format!("MOT17/mini/MOT17-{seq}-FRCNN/img1/000001.jpg")));
    }
    for p in &out {
        assert!(p.is_file(), "{} is missing", p.display());
    }
    out
}

#[test]
fn decoder_matches_pillow_pixel_for_pixel() {
    let Some(python) = common::python() else {
        return;
    };
    let Some(data) = common::data_dir() else {
        return;
    };
    let dir = common::temp_dir("io_jpeg_pillow");
    let out = Command::new(&python)
        .arg("-c")
        .arg(SCRIPT)
        .arg(&dir)
        .args(real_frames(&data))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cases: Vec<Case> =
        serde_json::from_slice(&std::fs::read(dir.join("cases.json")).unwrap()).unwrap();
    let mut failures = Vec::new();
    let (mut exact, mut fallback) = (0, 0);
    for c in &cases {
        let path = std::path::Path::new(&c.path);
        let want = std::fs::read(dir.join(format!("{}.rgb", c.name))).unwrap();
        let got = kestrel::io::frames::load_rgb(path).unwrap();
        assert_eq!(got.dimensions(), (c.width, c.height), "{}", c.name);
        let differ = got
            .as_raw()
            .iter()
            .zip(&want)
            .filter(|(a, b)| a != b)
            .count();
        let by_exact = kestrel::io::jpeg::decode_rgb(&std::fs::read(path).unwrap())
            .unwrap()
            .is_some();
        if c.exact {
            exact += 1;
            if !by_exact {
                failures.push(format!("{}: left to the fallback decoder", c.name));
            } else if differ > 0 {
                failures.push(format!(
                    "{}: {differ} of {} samples differ",
                    c.name,
                    want.len()
                ));
            }
        } else {
            fallback += 1;
            assert!(!by_exact, "{}: expected to be left to `image`", c.name);
            eprintln!(
                "{} (the `image` crate): {differ} of {} samples differ from Pillow",
                c.name,
                want.len()
            );
        }
    }
    eprintln!(
        "{exact} files decoded by kestrel's decoder against Pillow, {} identical; {fallback} left to `image`",
        exact - failures.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
