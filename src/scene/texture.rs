//! Procedural textures: value noise, the terrain the camera flies over, and the objects' own patterns.
//!
//! Textures are stored as linear `f32` RGB (0..255) and sampled bilinearly, so sub-pixel motion of the
//! camera or of an object changes the rendered pixels smoothly — what Lucas-Kanade needs to see motion.

use crate::rng::{SplitMix64, hash_unit};

/// An RGB texture of `f32` samples in 0..255, texel `(i, j)` centred at `(i + 0.5, j + 0.5)`.
#[derive(Debug, Clone)]
pub(crate) struct Texture {
    pub w: usize,
    pub h: usize,
    pub data: Vec<[f32; 3]>,
}

impl Texture {
    fn filled(w: usize, h: usize, c: [f32; 3]) -> Self {
        Texture {
            w,
            h,
            data: vec![c; w * h],
        }
    }

    #[inline]
    fn at(&self, x: usize, y: usize) -> [f32; 3] {
        self.data[y * self.w + x]
    }

    /// Bilinear sample at continuous texture coordinates, clamped at the edges.
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> [f32; 3] {
        let fx = (x - 0.5).clamp(0.0, (self.w - 1) as f64);
        let fy = (y - 0.5).clamp(0.0, (self.h - 1) as f64);
        let x0 = fx.floor() as usize;
        let y0 = fy.floor() as usize;
        let x1 = (x0 + 1).min(self.w - 1);
        let y1 = (y0 + 1).min(self.h - 1);
        let ax = (fx - x0 as f64) as f32;
        let ay = (fy - y0 as f64) as f32;
        let (p00, p10, p01, p11) = (
            self.at(x0, y0),
            self.at(x1, y0),
            self.at(x0, y1),
            self.at(x1, y1),
        );
        let mut out = [0.0f32; 3];
        for c in 0..3 {
            let top = p00[c] + (p10[c] - p00[c]) * ax;
            let bottom = p01[c] + (p11[c] - p01[c]) * ax;
            out[c] = top + (bottom - top) * ay;
        }
        out
    }

    fn blend_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [f32; 3], alpha: f32) {
        let xa = x0.max(0.0).floor() as usize;
        let ya = y0.max(0.0).floor() as usize;
        let xb = (x1.min(self.w as f64).ceil().max(0.0) as usize).min(self.w);
        let yb = (y1.min(self.h as f64).ceil().max(0.0) as usize).min(self.h);
        for y in ya..yb {
            let cy = overlap(y as f64, y as f64 + 1.0, y0, y1);
            for x in xa..xb {
                let a = alpha * (cy * overlap(x as f64, x as f64 + 1.0, x0, x1)) as f32;
                let p = &mut self.data[y * self.w + x];
                for k in 0..3 {
                    p[k] += (c[k] - p[k]) * a;
                }
            }
        }
    }

    fn blend_disc(&mut self, cx: f64, cy: f64, r: f64, c: [f32; 3], alpha: f32) {
        let xa = (cx - r - 1.0).max(0.0) as usize;
        let ya = (cy - r - 1.0).max(0.0) as usize;
        let xb = ((cx + r + 2.0).max(0.0) as usize).min(self.w);
        let yb = ((cy + r + 2.0).max(0.0) as usize).min(self.h);
        for y in ya..yb {
            for x in xa..xb {
                let d = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt();
                // One pixel of soft edge keeps the disc's outline sub-pixel accurate.
                let cover = (r + 0.5 - d).clamp(0.0, 1.0) as f32;
                if cover > 0.0 {
                    let p = &mut self.data[y * self.w + x];
                    for k in 0..3 {
                        p[k] += (c[k] - p[k]) * alpha * cover;
                    }
                }
            }
        }
    }
}

/// Length of the overlap of `[a0, a1]` and `[b0, b1]`.
#[inline]
pub(crate) fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

#[inline]
fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

/// Value noise in `[0, 1)`: random values on a lattice of spacing `cell`, smoothstep-interpolated.
fn value_noise(seed: u64, octave: i64, x: f64, y: f64, cell: f64) -> f64 {
    let gx = x / cell;
    let gy = y / cell;
    let ix = gx.floor();
    let iy = gy.floor();
    let (tx, ty) = (smooth(gx - ix), smooth(gy - iy));
    let (ix, iy) = (ix as i64, iy as i64);
    let v00 = hash_unit(seed, ix, iy, octave);
    let v10 = hash_unit(seed, ix + 1, iy, octave);
    let v01 = hash_unit(seed, ix, iy + 1, octave);
    let v11 = hash_unit(seed, ix + 1, iy + 1, octave);
    let top = v00 + (v10 - v00) * tx;
    let bottom = v01 + (v11 - v01) * tx;
    top + (bottom - top) * ty
}

/// Fractal sum of value-noise octaves, normalised to `[0, 1)`.
fn fbm(seed: u64, x: f64, y: f64, base_cell: f64, octaves: u32) -> f64 {
    let (mut sum, mut norm, mut amp, mut cell) = (0.0, 0.0, 1.0, base_cell);
    for o in 0..octaves {
        sum += amp * value_noise(seed, o as i64, x, y, cell);
        norm += amp;
        amp *= 0.55;
        cell *= 0.5;
    }
    sum / norm
}

fn lerp3(a: [f32; 3], b: [f32; 3], t: f64) -> [f32; 3] {
    let t = t as f32;
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn scale3(a: [f32; 3], s: f64) -> [f32; 3] {
    let s = s as f32;
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Terrain colours seen from above: grass, dry grass, soil, gravel.
const GROUND: [[f32; 3]; 4] = [
    [78.0, 112.0, 56.0],
    [150.0, 142.0, 92.0],
    [118.0, 92.0, 64.0],
    [128.0, 126.0, 120.0],
];

/// The terrain under the camera, `w` x `h` world pixels: colour regions from low-frequency noise, detail
/// from several octaves, fields with sharp edges, roads with dashed markings and scattered bushes and rocks,
/// so every part of the view has Shi-Tomasi corners.
pub(crate) fn background(rng: &mut SplitMix64, w: usize, h: usize) -> Texture {
    let seed = rng.next_u64();
    let detail_seed = rng.next_u64();
    let mut tex = Texture::filled(w, h, [0.0; 3]);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
            let region = fbm(seed, fx, fy, 180.0, 2) * (GROUND.len() - 1) as f64;
            let i = (region.floor() as usize).min(GROUND.len() - 2);
            let base = lerp3(GROUND[i], GROUND[i + 1], smooth(region - i as f64));
            let detail = fbm(detail_seed, fx, fy, 24.0, 4);
            tex.data[y * w + x] = scale3(base, 0.7 + 0.6 * detail);
        }
    }

    let area = (w * h) as f64;
    // Fields: tilled or mown rectangles with sharp borders.
    let fields = (area / 40_000.0).ceil() as usize + 1;
    for _ in 0..fields {
        let (fw, fh) = (rng.range(40.0, 160.0), rng.range(30.0, 120.0));
        let (x0, y0) = (rng.range(-20.0, w as f64), rng.range(-20.0, h as f64));
        let c = GROUND[rng.below(GROUND.len() as u64) as usize];
        let c = scale3(c, rng.range(0.75, 1.25));
        tex.blend_rect(x0, y0, x0 + fw, y0 + fh, c, 0.55);
        // Furrows across the field.
        let period = rng.range(6.0, 12.0);
        let mut fy = y0 + period / 2.0;
        while fy < y0 + fh {
            tex.blend_rect(x0, fy, x0 + fw, fy + 1.5, scale3(c, 0.6), 0.5);
            fy += period;
        }
    }

    // Roads: grey strips with dashed centre lines (strong, well-spaced corners).
    let roads = 1 + (area / 250_000.0) as usize;
    for r in 0..roads {
        let width = rng.range(10.0, 18.0);
        let asphalt = [72.0, 72.0, 78.0];
        let dash = [225.0, 225.0, 215.0];
        if r % 2 == 0 {
            let y0 = rng.range(0.1, 0.9) * h as f64;
            tex.blend_rect(0.0, y0, w as f64, y0 + width, asphalt, 0.95);
            let mut x = rng.range(0.0, 20.0);
            while x < w as f64 {
                tex.blend_rect(
                    x,
                    y0 + width / 2.0 - 1.0,
                    x + 9.0,
                    y0 + width / 2.0 + 1.0,
                    dash,
                    1.0,
                );
                x += 22.0;
            }
        } else {
            let x0 = rng.range(0.1, 0.9) * w as f64;
            tex.blend_rect(x0, 0.0, x0 + width, h as f64, asphalt, 0.95);
            let mut y = rng.range(0.0, 20.0);
            while y < h as f64 {
                tex.blend_rect(
                    x0 + width / 2.0 - 1.0,
                    y,
                    x0 + width / 2.0 + 1.0,
                    y + 9.0,
                    dash,
                    1.0,
                );
                y += 22.0;
            }
        }
    }

    // Bushes (dark) and rocks (light).
    let spots = (area / 700.0) as usize;
    for _ in 0..spots {
        let (cx, cy) = (rng.range(0.0, w as f64), rng.range(0.0, h as f64));
        let r = rng.range(1.2, 4.5);
        let c = if rng.next_f64() < 0.6 {
            [
                rng.range(25.0, 55.0) as f32,
                rng.range(45.0, 80.0) as f32,
                30.0,
            ]
        } else {
            let g = rng.range(170.0, 220.0) as f32;
            [g, g, g * 0.95]
        };
        tex.blend_disc(cx, cy, r, c, 0.9);
    }
    tex
}

/// How an object is painted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Pattern {
    /// Two colours in a checkerboard.
    Checker,
    /// Diagonal stripes.
    Stripes,
    /// Noise blobs in two colours.
    Blobs,
    /// A vehicle seen from above: body, darker windows, light roof.
    Vehicle,
}

impl Pattern {
    /// All patterns, for random choice.
    pub const ALL: [Pattern; 4] = [
        Pattern::Checker,
        Pattern::Stripes,
        Pattern::Blobs,
        Pattern::Vehicle,
    ];
}

/// Saturated colours that stand out from the terrain.
const PAINT: [[f32; 3]; 8] = [
    [220.0, 40.0, 40.0],
    [240.0, 200.0, 30.0],
    [40.0, 90.0, 230.0],
    [240.0, 120.0, 20.0],
    [170.0, 50.0, 200.0],
    [20.0, 200.0, 210.0],
    [245.0, 245.0, 245.0],
    [30.0, 30.0, 35.0],
];

/// An object's own texture, `w` x `h` texels, with a dark outline so its extent is visible on any ground.
pub(crate) fn object_texture(seed: u64, pattern: Pattern, w: usize, h: usize) -> Texture {
    let mut rng = SplitMix64::new(seed);
    let a = PAINT[rng.below(PAINT.len() as u64) as usize];
    let mut b = PAINT[rng.below(PAINT.len() as u64) as usize];
    if a == b {
        b = scale3(a, 0.35);
    }
    let noise_seed = rng.next_u64();
    let cell = rng.range(4.0, 9.0);
    let angle = rng.range(0.0, std::f64::consts::PI);
    let (ca, sa) = (angle.cos(), angle.sin());
    let mut tex = Texture::filled(w, h, a);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
            let c = match pattern {
                Pattern::Checker => {
                    if ((fx / cell).floor() as i64 + (fy / cell).floor() as i64) % 2 == 0 {
                        a
                    } else {
                        b
                    }
                }
                Pattern::Stripes => {
                    let t = (fx * ca + fy * sa) / cell;
                    if t.rem_euclid(2.0) < 1.0 { a } else { b }
                }
                Pattern::Blobs => {
                    if value_noise(noise_seed, 0, fx, fy, cell) > 0.5 {
                        a
                    } else {
                        b
                    }
                }
                Pattern::Vehicle => {
                    let (u, v) = (fx / w as f64, fy / h as f64);
                    let long = w >= h;
                    let (along, across) = if long { (u, v) } else { (v, u) };
                    if (0.18..0.32).contains(&along) || (0.68..0.80).contains(&along) {
                        [35.0, 45.0, 60.0] // windscreen and rear window
                    } else if (0.38..0.62).contains(&along) && (0.25..0.75).contains(&across) {
                        scale3(a, 1.25) // roof
                    } else {
                        a
                    }
                }
            };
            // Fine grain so flow has texture inside flat colour regions too.
            let grain = 0.88 + 0.24 * hash_unit(noise_seed, x as i64, y as i64, 7);
            tex.data[y * w + x] = scale3(c, grain);
        }
    }
    // Dark outline one texel wide.
    for y in 0..h {
        for x in 0..w {
            if x == 0 || y == 0 || x + 1 == w || y + 1 == h {
                let p = tex.data[y * w + x];
                tex.data[y * w + x] = scale3(p, 0.35);
            }
        }
    }
    for p in &mut tex.data {
        for c in p.iter_mut() {
            *c = c.clamp(0.0, 255.0);
        }
    }
    tex
}

/// The index into the paint list of an object texture's main colour (the first draw of
/// [`object_texture`]), so that two objects can be given different main colours.
pub(crate) fn first_paint(seed: u64) -> u64 {
    SplitMix64::new(seed).below(PAINT.len() as u64)
}

/// An occluder's surface, `w` x `h` texels: weathered concrete (grey with noise and horizontal joints), in
/// no paint colour, with a dark outline.
pub(crate) fn occluder_texture(seed: u64, w: usize, h: usize) -> Texture {
    let mut rng = SplitMix64::new(seed);
    let base = rng.range(105.0, 150.0);
    let noise_seed = rng.next_u64();
    let joint = rng.range(14.0, 24.0);
    let mut tex = Texture::filled(w, h, [0.0; 3]);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
            let g = base * (0.8 + 0.4 * fbm(noise_seed, fx, fy, 12.0, 3));
            let g = if fy % joint < 1.5 { g * 0.7 } else { g };
            let edge = x < 2 || y < 2 || x + 2 >= w || y + 2 >= h;
            let g = if edge { g * 0.45 } else { g };
            tex.data[y * w + x] = [g as f32, g as f32, (g * 0.97) as f32];
        }
    }
    tex
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_sample_interpolates_between_texel_centres() {
        let mut t = Texture::filled(2, 1, [0.0; 3]);
        t.data[1] = [100.0, 50.0, 10.0];
        assert_eq!(t.sample(0.5, 0.5), [0.0, 0.0, 0.0]);
        assert_eq!(t.sample(1.5, 0.5), [100.0, 50.0, 10.0]);
        assert_eq!(t.sample(1.0, 0.5), [50.0, 25.0, 5.0]);
        // Clamped outside.
        assert_eq!(t.sample(-3.0, 0.5), [0.0, 0.0, 0.0]);
    }

    #[test]
    fn overlap_lengths() {
        assert_eq!(overlap(0.0, 1.0, 0.25, 3.0), 0.75);
        assert_eq!(overlap(0.0, 1.0, 2.0, 3.0), 0.0);
    }

    #[test]
    fn value_noise_is_continuous_and_bounded() {
        for i in 0..1000 {
            let x = i as f64 * 0.37;
            let v = value_noise(3, 0, x, 1.3, 8.0);
            let v2 = value_noise(3, 0, x + 1e-6, 1.3, 8.0);
            assert!((0.0..1.0).contains(&v));
            assert!((v - v2).abs() < 1e-5);
        }
    }
}
