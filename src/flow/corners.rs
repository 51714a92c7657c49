//! Shi-Tomasi "good features to track" (and Harris), with OpenCV's `goodFeaturesToTrack` semantics.
//!
//! 1. 3x3 Sobel derivatives (reflect-101), the structure tensor `(Ix^2, IxIy, Iy^2)` summed over a
//!    `block_size` box (reflect-101), scaled as `cornerMinEigenVal` scales it (`1 / (4 * block * 255)` per
//!    derivative). Sums are exact integers here; OpenCV computes the same quantities in `f32`.
//! 2. Response: the smaller eigenvalue (Shi-Tomasi) or `det - k * trace^2` (Harris).
//! 3. Keep pixels (not on the outermost row/column) whose response exceeds `quality_level` times the best
//!    response, that are a 3x3 local maximum and lie inside the mask.
//! 4. Strongest first (ties: later pixel first, as OpenCV's sort does), greedily drop candidates closer than
//!    `min_distance` to an accepted corner (a grid of `min_distance` cells), stop at `max_corners`.

use super::Point2;
use super::gradient::{DerivScratch, derivs_by_row, reflect101};
use super::gray::GrayImage;
use crate::geometry::BBox;

/// Corner detector parameters. `Default` is OpenCV's `goodFeaturesToTrack` with the values used by its
/// samples: 500 corners, quality 0.01, distance 7, block 7, Shi-Tomasi (Harris k 0.04 when enabled).
#[derive(Debug, Clone, PartialEq)]
pub struct CornerParams {
    /// At most this many corners, strongest first (0 = no limit).
    pub max_corners: usize,
    /// Minimum response relative to the strongest one (0..1).
    pub quality_level: f64,
    /// Minimum Euclidean distance between returned corners (pixels).
    pub min_distance: f64,
    /// Side of the box over which the structure tensor is summed.
    pub block_size: usize,
    /// Harris response instead of the minimum eigenvalue.
    pub use_harris: bool,
    /// Harris' `k`.
    pub harris_k: f64,
}

impl Default for CornerParams {
    fn default() -> Self {
        CornerParams {
            max_corners: 500,
            quality_level: 0.01,
            min_distance: 7.0,
            block_size: 7,
            use_harris: false,
            harris_k: 0.04,
        }
    }
}

/// Reusable buffers for [`good_features_to_track`].
#[derive(Debug, Default, Clone)]
pub struct CornerWorkspace {
    dx: Vec<i16>,
    dy: Vec<i16>,
    scratch: DerivScratch,
    col: [Vec<i32>; 3],
    ring: Vec<[Vec<i32>; 3]>,
    padded: [Vec<i32>; 3],
    rowsum: [Vec<i32>; 3],
    eig: Vec<f32>,
    candidates: Vec<(f32, u32)>,
    grid: Vec<u32>,
    grid_next: Vec<u32>,
    accepted: Vec<Point2>,
    mask: Vec<u8>,
}

/// Detects corners in `img` into `out` (cleared first), strongest first; coordinates are integer pixel centres.
/// `roi`, when given, restricts the corners to that box (pixel centres inside it).
///
/// ```
/// use kestrel::flow::{GrayImage, CornerParams, CornerWorkspace, good_features_to_track};
/// // A white square on black: four corners.
/// let mut img = GrayImage::filled(40, 40, 0);
/// for y in 10..30 { for x in 10..30 { img.data[y * 40 + x] = 255; } }
/// let mut out = Vec::new();
/// good_features_to_track(&img, &CornerParams::default(), None, &mut CornerWorkspace::default(), &mut out);
/// assert_eq!(out.len(), 4);
/// ```
pub fn good_features_to_track(
    img: &GrayImage,
    params: &CornerParams,
    roi: Option<BBox>,
    ws: &mut CornerWorkspace,
    out: &mut Vec<Point2>,
) {
    match roi {
        None => corners_masked(img, params, None, ws, out),
        Some(b) => {
            let mut mask = std::mem::take(&mut ws.mask);
            mask.clear();
            mask.resize(img.width * img.height, 0);
            let x0 = b.x1.ceil().max(0.0) as usize;
            let y0 = b.y1.ceil().max(0.0) as usize;
            let x1 = (b.x2.floor() + 1.0).clamp(0.0, img.width as f64) as usize;
            let y1 = (b.y2.floor() + 1.0).clamp(0.0, img.height as f64) as usize;
            for y in y0..y1.max(y0) {
                mask[y * img.width + x0.min(x1)..y * img.width + x1].fill(1);
            }
            corners_masked(img, params, Some(&mask), ws, out);
            ws.mask = mask;
        }
    }
}

/// [`good_features_to_track`] with a per-pixel mask (`w * h` bytes, non-zero = allowed), OpenCV's `mask`
/// argument; the best response (for the quality threshold) is taken inside the mask too.
pub fn corners_masked(
    img: &GrayImage,
    params: &CornerParams,
    mask: Option<&[u8]>,
    ws: &mut CornerWorkspace,
    out: &mut Vec<Point2>,
) {
    out.clear();
    let (w, h) = (img.width, img.height);
    if w < 3 || h < 3 || params.block_size == 0 {
        return;
    }
    if let Some(m) = mask {
        assert_eq!(m.len(), w * h, "corner mask must hold width * height bytes");
    }
    response(img, params, ws);

    // Step 3: threshold and 3x3 local maxima.
    let eig = &ws.eig;
    let max_val = match mask {
        None => eig.iter().fold(0.0f32, |m, &v| m.max(v)),
        Some(m) => eig.iter().zip(m).fold(
            0.0f32,
            |acc, (&v, &k)| if k != 0 { acc.max(v) } else { acc },
        ),
    };
    let thresh = (max_val as f64 * params.quality_level) as f32;
    let cands = &mut ws.candidates;
    cands.clear();
    for y in 1..h - 1 {
        let r0 = &eig[(y - 1) * w..y * w];
        let r1 = &eig[y * w..(y + 1) * w];
        let r2 = &eig[(y + 1) * w..(y + 2) * w];
        for x in 1..w - 1 {
            let v = r1[x];
            // OpenCV zeroes responses <= thresh, dilates, and keeps v != 0 && v == max: a neighbour at or
            // below the threshold counts as 0 < v, so only neighbours above it can beat v.
            if v <= thresh || v <= 0.0 {
                continue;
            }
            if r0[x - 1] > v
                || r0[x] > v
                || r0[x + 1] > v
                || r1[x - 1] > v
                || r1[x + 1] > v
                || r2[x - 1] > v
                || r2[x] > v
                || r2[x + 1] > v
            {
                continue;
            }
            let i = y * w + x;
            if mask.is_some_and(|m| m[i] == 0) {
                continue;
            }
            cands.push((v, i as u32));
        }
    }
    // Strongest first; equal responses: higher address first (OpenCV's greaterThanPtr).
    cands.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)));

    // Step 4: minimum distance on a grid of cells of side min_distance.
    let max_corners = if params.max_corners == 0 {
        usize::MAX
    } else {
        params.max_corners
    };
    if params.min_distance < 1.0 {
        for &(_, i) in cands.iter().take(max_corners) {
            let i = i as usize;
            out.push(Point2::new((i % w) as f32, (i / w) as f32));
        }
        return;
    }
    let cell = params.min_distance.round().max(1.0) as usize;
    let gw = w.div_ceil(cell);
    let gh = h.div_ceil(cell);
    let min_d2 = (params.min_distance * params.min_distance) as f32;
    // Each grid cell holds a linked list of accepted corners (head in `grid`, links in `grid_next`).
    const NONE: u32 = u32::MAX;
    ws.grid.clear();
    ws.grid.resize(gw * gh, NONE);
    ws.grid_next.clear();
    ws.accepted.clear();
    for &(_, i) in cands.iter() {
        let i = i as usize;
        let (x, y) = (i % w, i / w);
        let (cx, cy) = (x / cell, y / cell);
        let (xf, yf) = (x as f32, y as f32);
        let mut good = true;
        'cells: for yy in cy.saturating_sub(1)..=(cy + 1).min(gh - 1) {
            for xx in cx.saturating_sub(1)..=(cx + 1).min(gw - 1) {
                let mut k = ws.grid[yy * gw + xx];
                while k != NONE {
                    let q = ws.accepted[k as usize];
                    let (dx, dy) = (xf - q.x, yf - q.y);
                    if dx * dx + dy * dy < min_d2 {
                        good = false;
                        break 'cells;
                    }
                    k = ws.grid_next[k as usize];
                }
            }
        }
        if good {
            let k = ws.accepted.len() as u32;
            ws.accepted.push(Point2::new(xf, yf));
            ws.grid_next.push(ws.grid[cy * gw + cx]);
            ws.grid[cy * gw + cx] = k;
            out.push(Point2::new(xf, yf));
            if out.len() == max_corners {
                break;
            }
        }
    }
}

/// Steps 1-2: the corner response of every pixel into `ws.eig`.
fn response(img: &GrayImage, params: &CornerParams, ws: &mut CornerWorkspace) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected at run time.
        unsafe { response_avx2(img, params, ws) };
        return;
    }
    response_impl(img, params, ws);
}

/// [`response`] compiled with AVX2 enabled (same loops, wider vectors).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn response_avx2(img: &GrayImage, params: &CornerParams, ws: &mut CornerWorkspace) {
    response_impl(img, params, ws);
}

#[inline(always)]
fn response_impl(img: &GrayImage, params: &CornerParams, ws: &mut CornerWorkspace) {
    let (w, h) = (img.width, img.height);
    let bs = params.block_size;
    let CornerWorkspace {
        dx,
        dy,
        scratch,
        col,
        ring,
        padded,
        rowsum,
        eig,
        ..
    } = ws;
    dx.resize(w * h, 0);
    dy.resize(w * h, 0);
    derivs_by_row(&img.data, w, w, h, 1, 2, scratch, |y, gx, gy| {
        dx[y * w..(y + 1) * w].copy_from_slice(gx);
        dy[y * w..(y + 1) * w].copy_from_slice(gy);
    });
    eig.resize(w * h, 0.0);

    // cornerMinEigenVal scales each derivative by 1 / (2^(3-1) * block * 255).
    let s = 1.0 / (4.0 * bs as f64 * 255.0);
    let s2 = s * s;
    let k = params.harris_k;
    let r = (bs / 2) as isize; // OpenCV's anchor for even blocks is block/2 too
    let lo = r;
    let hi = bs as isize - 1 - r;

    // Vertical box sums of the products, maintained incrementally over rows y-lo ..= y+hi (reflect-101):
    // the products of each entering row are kept in a ring of `bs` rows and subtracted when it leaves.
    for c in col.iter_mut() {
        c.clear();
        c.resize(w, 0);
    }
    ring.resize_with(bs, Default::default);
    for slot in ring.iter_mut() {
        for ch in slot.iter_mut() {
            ch.resize(w, 0);
        }
    }
    for p in padded.iter_mut() {
        p.resize(w + bs - 1, 0);
    }
    for rs in rowsum.iter_mut() {
        rs.resize(w, 0);
    }
    let enter = |col: &mut [Vec<i32>; 3], slot: &mut [Vec<i32>; 3], yy: usize, first: bool| {
        let gx = &dx[yy * w..(yy + 1) * w];
        let gy = &dy[yy * w..(yy + 1) * w];
        let [cxx, cxy, cyy] = col;
        let [sxx, sxy, syy] = slot;
        for i in 0..w {
            let (a, b) = (gx[i] as i32, gy[i] as i32);
            let (pxx, pxy, pyy) = (a * a, a * b, b * b);
            if first {
                cxx[i] += pxx;
                cxy[i] += pxy;
                cyy[i] += pyy;
            } else {
                cxx[i] += pxx - sxx[i];
                cxy[i] += pxy - sxy[i];
                cyy[i] += pyy - syy[i];
            }
            sxx[i] = pxx;
            sxy[i] = pxy;
            syy[i] = pyy;
        }
    };
    let mut next_slot = 0;
    for t in -lo..=hi {
        enter(col, &mut ring[next_slot], reflect101(t, h), true);
        next_slot = (next_slot + 1) % bs;
    }
    for y in 0..h {
        if y > 0 {
            // The oldest row's slot is the next one to be overwritten.
            enter(
                col,
                &mut ring[next_slot],
                reflect101(y as isize + hi, h),
                false,
            );
            next_slot = (next_slot + 1) % bs;
        }
        // Horizontal box: pad the column sums by reflect-101, then add `bs` shifted copies (vectorises).
        for ch in 0..3 {
            let c = &col[ch];
            let p = &mut padded[ch];
            p[lo as usize..lo as usize + w].copy_from_slice(c);
            for k in 1..=lo {
                p[(lo - k) as usize] = c[reflect101(-k, w)];
            }
            for k in 1..=hi {
                p[lo as usize + w - 1 + k as usize] = c[reflect101(w as isize - 1 + k, w)];
            }
            let rsum = &mut rowsum[ch];
            rsum.copy_from_slice(&p[..w]);
            for k in 1..bs {
                for (r, v) in rsum.iter_mut().zip(&p[k..k + w]) {
                    *r += v;
                }
            }
        }
        let erow = &mut eig[y * w..(y + 1) * w];
        let (sxx, sxy, syy) = (&rowsum[0], &rowsum[1], &rowsum[2]);
        // Zipped slices: no bounds checks, so these vectorise (sqrtpd for the eigenvalue).
        let sums = sxx[..w].iter().zip(&sxy[..w]).zip(&syy[..w]);
        if params.use_harris {
            for (e, ((&xx, &xy), &yy)) in erow.iter_mut().zip(sums) {
                let a = xx as f64 * s2;
                let b = xy as f64 * s2;
                let c = yy as f64 * s2;
                *e = (a * c - b * b - k * (a + c) * (a + c)) as f32;
            }
        } else {
            for (e, ((&xx, &xy), &yy)) in erow.iter_mut().zip(sums) {
                let a = xx as f64 * 0.5;
                let b = xy as f64;
                let c = yy as f64 * 0.5;
                *e = (((a + c) - ((a - c) * (a - c) + b * b).sqrt()) * s2) as f32;
            }
        }
    }
}
