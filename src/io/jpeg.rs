//! A baseline JPEG decoder that reproduces libjpeg-turbo's default output bit for bit.
//!
//! The reference detections and embeddings were computed on frames decoded by OpenCV, i.e. libjpeg-turbo
//! with its defaults: the accurate integer IDCT (`JDCT_ISLOW`, `jidctint.c`), "fancy" triangular chroma
//! upsampling (`jdsample.c`) and fixed-point YCbCr to RGB (`jdcolor.c`). The `image` crate's decoder differs
//! by a few intensity levels on many pixels, which moves detector scores by more than 0.002 on a fifth of the
//! boxes; this decoder removes that difference for the baseline Huffman JPEGs cameras and datasets use.
//! [`crate::io::frames`] reads every frame through it.
//!
//! Supported: SOF0 / SOF1 (8-bit Huffman, sequential), 1 or 3 components, any sampling factors (2x1, 2x2 and
//! 1x2 with libjpeg-turbo's fancy upsampling, others by replication), restart intervals. Anything else
//! (progressive, arithmetic coding, 12-bit, CMYK) returns `Ok(None)`, and [`crate::io::frames`] hands the
//! bytes to the `image` crate. `tests/io/jpeg_pillow.rs` checks every supported case against Pillow's
//! libjpeg-turbo, pixel for pixel.

use image::RgbImage;

use crate::{Error, Result};

fn bad(msg: impl Into<String>) -> Error {
    Error::Other(format!("corrupt JPEG: {}", msg.into()))
}

/// Natural order index of the k-th coefficient in zig-zag order.
const ZIGZAG: [usize; 64] = [
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20,
    13, 6, 7, 14, 21, 28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59,
    52, 45, 38, 31, 39, 46, 53, 60, 61, 54, 47, 55, 62, 63,
];

/// Canonical Huffman table with a 9-bit fast path.
#[derive(Clone)]
struct Huffman {
    /// (symbol, code length) for every 9-bit prefix; length 0 = longer code.
    fast: Vec<(u8, u8)>,
    maxcode: [i32; 18],
    valptr: [i32; 17],
    mincode: [i32; 17],
    values: Vec<u8>,
}

const FAST_BITS: u32 = 9;

impl Huffman {
    fn new(counts: &[u8; 16], values: Vec<u8>) -> Result<Self> {
        let mut fast = vec![(0u8, 0u8); 1 << FAST_BITS];
        let mut maxcode = [-1i32; 18];
        let mut valptr = [0i32; 17];
        let mut mincode = [0i32; 17];
        let mut code = 0i32;
        let mut k = 0usize;
        for len in 1..=16usize {
            let n = counts[len - 1] as usize;
            valptr[len] = k as i32;
            mincode[len] = code;
            for _ in 0..n {
                if k >= values.len() {
                    return Err(bad("Huffman table has fewer values than codes"));
                }
                if len as u32 <= FAST_BITS {
                    let shift = FAST_BITS - len as u32;
                    let base = (code as usize) << shift;
                    for j in 0..(1usize << shift) {
                        if base + j < fast.len() {
                            fast[base + j] = (values[k], len as u8);
                        }
                    }
                }
                code += 1;
                k += 1;
            }
            maxcode[len] = if n > 0 { code - 1 } else { -1 };
            code <<= 1;
        }
        maxcode[17] = i32::MAX;
        Ok(Huffman {
            fast,
            maxcode,
            valptr,
            mincode,
            values,
        })
    }
}

/// Entropy-coded segment reader: byte stuffing, markers, zero fill past the end (as libjpeg does).
struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    acc: u64,
    n: u32,
    /// A marker was reached; no more data bytes until it is consumed.
    marker: Option<u8>,
}

impl<'a> Bits<'a> {
    fn new(data: &'a [u8], pos: usize) -> Self {
        Bits {
            data,
            pos,
            acc: 0,
            n: 0,
            marker: None,
        }
    }

    #[inline]
    fn fill(&mut self) {
        while self.n <= 56 {
            let mut byte = 0u8;
            if self.marker.is_none() && self.pos < self.data.len() {
                let b = self.data[self.pos];
                if b == 0xFF {
                    let next = self.data.get(self.pos + 1).copied().unwrap_or(0xD9);
                    if next == 0x00 {
                        self.pos += 2;
                        byte = 0xFF;
                    } else if next == 0xFF {
                        // Fill bytes before a marker.
                        self.pos += 1;
                        continue;
                    } else {
                        self.marker = Some(next);
                    }
                } else {
                    self.pos += 1;
                    byte = b;
                }
            }
            self.acc |= (byte as u64) << (56 - self.n);
            self.n += 8;
        }
    }

    #[inline]
    fn peek(&mut self, k: u32) -> u32 {
        if self.n < k {
            self.fill();
        }
        (self.acc >> (64 - k)) as u32
    }

    #[inline]
    fn skip(&mut self, k: u32) {
        self.acc <<= k;
        self.n -= k;
    }

    #[inline]
    fn get(&mut self, k: u32) -> u32 {
        if k == 0 {
            return 0;
        }
        let v = self.peek(k);
        self.skip(k);
        v
    }

    #[inline]
    fn decode(&mut self, h: &Huffman) -> Result<u8> {
        let p = self.peek(FAST_BITS) as usize;
        let (sym, len) = h.fast[p];
        if len > 0 {
            self.skip(len as u32);
            return Ok(sym);
        }
        let mut code = self.get(FAST_BITS) as i32;
        let mut len = FAST_BITS as usize;
        while len < 17 && code > h.maxcode[len] {
            code = (code << 1) | self.get(1) as i32;
            len += 1;
        }
        if len > 16 {
            return Err(bad("invalid Huffman code"));
        }
        let idx = h.valptr[len] + code - h.mincode[len];
        h.values
            .get(idx as usize)
            .copied()
            .ok_or_else(|| bad("Huffman code out of range"))
    }

    /// `HUFF_EXTEND(receive(s), s)`.
    #[inline]
    fn receive_extend(&mut self, s: u8) -> i32 {
        if s == 0 {
            return 0;
        }
        let v = self.get(s as u32) as i32;
        if v < (1 << (s - 1)) {
            v - (1 << s) + 1
        } else {
            v
        }
    }

    /// Drops buffered bits and consumes the expected RST marker (libjpeg tolerates a missing one).
    fn restart(&mut self) {
        self.acc = 0;
        self.n = 0;
        if let Some(m) = self.marker
            && (0xD0..=0xD7).contains(&m)
        {
            self.pos += 2;
            self.marker = None;
            return;
        }
        // Scan forward to the next marker.
        while self.pos + 1 < self.data.len() {
            if self.data[self.pos] == 0xFF && (0xD0..=0xD7).contains(&self.data[self.pos + 1]) {
                self.pos += 2;
                break;
            }
            self.pos += 1;
        }
        self.marker = None;
    }
}

#[derive(Clone, Debug)]
struct Component {
    id: u8,
    h: usize,
    v: usize,
    tq: usize,
    /// Blocks per row / column in the (MCU-padded) plane.
    bw: usize,
    bh: usize,
    /// Real downsampled size (`jdiv_round_up`).
    dw: usize,
    dh: usize,
    /// Decoded samples, `bw * 8` x `bh * 8`.
    plane: Vec<u8>,
    dc_table: usize,
    ac_table: usize,
    pred: i32,
}

// jidctint.c constants (CONST_BITS = 13).
const CONST_BITS: i32 = 13;
const PASS1_BITS: i32 = 2;
const FIX_0_298631336: i32 = 2446;
const FIX_0_390180644: i32 = 3196;
const FIX_0_541196100: i32 = 4433;
const FIX_0_765366865: i32 = 6270;
const FIX_0_899976223: i32 = 7373;
const FIX_1_175875602: i32 = 9633;
const FIX_1_501321110: i32 = 12299;
const FIX_1_847759065: i32 = 15137;
const FIX_1_961570560: i32 = 16069;
const FIX_2_053119869: i32 = 16819;
const FIX_2_562915447: i32 = 20995;
const FIX_3_072711026: i32 = 25172;

/// `DESCALE` in libjpeg's `JLONG` (64-bit on the platforms kestrel targets), then truncated to `int`.
#[inline]
fn descale(x: i64, n: i32) -> i32 {
    ((x + (1i64 << (n - 1))) >> n) as i32
}

/// libjpeg's post-IDCT range limit: `IDCT_range_limit[x & 1023]` (clamps, with wrap-around beyond +-512).
#[inline]
fn idct_limit(x: i32) -> u8 {
    let i = (x & 1023) as usize;
    match i {
        0..128 => (i + 128) as u8,
        128..512 => 255,
        512..896 => 0,
        _ => (i - 896) as u8,
    }
}

/// `jpeg_idct_islow`: coefficients in natural order, dequantised inside as libjpeg does.
fn idct_islow(coef: &[i32; 64], q: &[u16; 64], out: &mut [u8], stride: usize) {
    let mut ws = [0i32; 64];
    // Pass 1: columns.
    for c in 0..8 {
        let dq = |r: usize| coef[r * 8 + c] as i64 * q[r * 8 + c] as i64;
        if (1..8).all(|r| coef[r * 8 + c] == 0) {
            let dc = (dq(0) << PASS1_BITS) as i32;
            for r in 0..8 {
                ws[r * 8 + c] = dc;
            }
            continue;
        }
        let (o0, o1, o2, o3, o4, o5, o6, o7) =
            idct_1d(dq(0), dq(1), dq(2), dq(3), dq(4), dq(5), dq(6), dq(7));
        let n = CONST_BITS - PASS1_BITS;
        ws[c] = descale(o0, n);
        ws[8 + c] = descale(o1, n);
        ws[16 + c] = descale(o2, n);
        ws[24 + c] = descale(o3, n);
        ws[32 + c] = descale(o4, n);
        ws[40 + c] = descale(o5, n);
        ws[48 + c] = descale(o6, n);
        ws[56 + c] = descale(o7, n);
    }
    // Pass 2: rows.
    let n = CONST_BITS + PASS1_BITS + 3;
    for r in 0..8 {
        let w = &ws[r * 8..r * 8 + 8];
        let o = &mut out[r * stride..r * stride + 8];
        if w[1..].iter().all(|&v| v == 0) {
            let v = idct_limit(descale(w[0] as i64, PASS1_BITS + 3));
            o.fill(v);
            continue;
        }
        let (o0, o1, o2, o3, o4, o5, o6, o7) = idct_1d(
            w[0] as i64,
            w[1] as i64,
            w[2] as i64,
            w[3] as i64,
            w[4] as i64,
            w[5] as i64,
            w[6] as i64,
            w[7] as i64,
        );
        o[0] = idct_limit(descale(o0, n));
        o[1] = idct_limit(descale(o1, n));
        o[2] = idct_limit(descale(o2, n));
        o[3] = idct_limit(descale(o3, n));
        o[4] = idct_limit(descale(o4, n));
        o[5] = idct_limit(descale(o5, n));
        o[6] = idct_limit(descale(o6, n));
        o[7] = idct_limit(descale(o7, n));
    }
}

/// The even/odd butterfly of `jidctint.c`, returning the 8 undescaled outputs.
#[allow(clippy::too_many_arguments)]
#[inline]
fn idct_1d(
    s0: i64,
    s1: i64,
    s2: i64,
    s3: i64,
    s4: i64,
    s5: i64,
    s6: i64,
    s7: i64,
) -> (i64, i64, i64, i64, i64, i64, i64, i64) {
    // Even part.
    let z1 = (s2 + s6) * (FIX_0_541196100 as i64);
    let tmp2 = z1 + s6 * (-FIX_1_847759065 as i64);
    let tmp3 = z1 + s2 * (FIX_0_765366865 as i64);
    let tmp0 = (s0 + s4) << CONST_BITS;
    let tmp1 = (s0 - s4) << CONST_BITS;
    let tmp10 = tmp0 + tmp3;
    let tmp13 = tmp0 - tmp3;
    let tmp11 = tmp1 + tmp2;
    let tmp12 = tmp1 - tmp2;
    // Odd part.
    let (t0, t1, t2, t3) = (s7, s5, s3, s1);
    let z1 = t0 + t3;
    let z2 = t1 + t2;
    let z3 = t0 + t2;
    let z4 = t1 + t3;
    let z5 = (z3 + z4) * FIX_1_175875602 as i64;
    let t0 = t0 * FIX_0_298631336 as i64;
    let t1 = t1 * FIX_2_053119869 as i64;
    let t2 = t2 * FIX_3_072711026 as i64;
    let t3 = t3 * FIX_1_501321110 as i64;
    let z1 = z1 * -(FIX_0_899976223 as i64);
    let z2 = z2 * -(FIX_2_562915447 as i64);
    let z3 = z3 * -(FIX_1_961570560 as i64) + z5;
    let z4 = z4 * -(FIX_0_390180644 as i64) + z5;
    let t0 = t0 + z1 + z3;
    let t1 = t1 + z2 + z4;
    let t2 = t2 + z2 + z3;
    let t3 = t3 + z1 + z4;
    (
        tmp10 + t3,
        tmp11 + t2,
        tmp12 + t1,
        tmp13 + t0,
        tmp13 - t0,
        tmp12 - t1,
        tmp11 - t2,
        tmp10 - t3,
    )
}

fn be16(d: &[u8], i: usize) -> Result<usize> {
    if i + 1 >= d.len() {
        return Err(bad("truncated header"));
    }
    Ok(((d[i] as usize) << 8) | d[i + 1] as usize)
}

/// Decodes a baseline JPEG to RGB exactly as libjpeg-turbo (and so OpenCV and Pillow) does.
/// `Ok(None)` when the file uses a feature this decoder leaves to others (see the module docs).
pub fn decode_rgb(data: &[u8]) -> Result<Option<RgbImage>> {
    if data.len() < 4 || data[0] != 0xFF || data[1] != 0xD8 {
        return Err(bad("no SOI marker (not a JPEG file)"));
    }
    let mut qt = [[0u16; 64]; 4];
    let mut dc_tables: [Option<Huffman>; 4] = [None, None, None, None];
    let mut ac_tables: [Option<Huffman>; 4] = [None, None, None, None];
    let mut comps: Vec<Component> = Vec::new();
    let (mut width, mut height) = (0usize, 0usize);
    let (mut hmax, mut vmax) = (1usize, 1usize);
    let mut restart_interval = 0usize;
    let mut adobe_transform: Option<u8> = None;
    let mut jfif = false;
    let mut frame_seen = false;
    let mut i = 2;
    loop {
        // Find the next marker (skipping fill bytes).
        while i < data.len() && data[i] != 0xFF {
            i += 1;
        }
        while i < data.len() && data[i] == 0xFF {
            i += 1;
        }
        if i >= data.len() {
            break;
        }
        let m = data[i];
        i += 1;
        match m {
            0xD8 | 0x01 | 0xD0..=0xD7 => continue,
            0xD9 => break,
            _ => {}
        }
        let len = be16(data, i)?;
        if len < 2 || i + len > data.len() {
            return Err(bad(format!(
                "segment 0x{m:02X} runs past the end of the file"
            )));
        }
        let seg = &data[i + 2..i + len];
        match m {
            0xC0 | 0xC1 => {
                if seg.len() < 6 || seg[0] != 8 {
                    return Ok(None);
                }
                height = be16(seg, 1)?;
                width = be16(seg, 3)?;
                let nc = seg[5] as usize;
                if width == 0 || height == 0 || !(nc == 1 || nc == 3) || seg.len() < 6 + 3 * nc {
                    return Ok(None);
                }
                for k in 0..nc {
                    let c = &seg[6 + 3 * k..9 + 3 * k];
                    let (h, v) = ((c[1] >> 4) as usize, (c[1] & 15) as usize);
                    if !(1..=4).contains(&h) || !(1..=4).contains(&v) || c[2] > 3 {
                        return Err(bad("invalid sampling factors or quantisation table"));
                    }
                    comps.push(Component {
                        id: c[0],
                        h,
                        v,
                        tq: c[2] as usize,
                        bw: 0,
                        bh: 0,
                        dw: 0,
                        dh: 0,
                        plane: Vec::new(),
                        dc_table: 0,
                        ac_table: 0,
                        pred: 0,
                    });
                }
                hmax = comps.iter().map(|c| c.h).max().unwrap_or(1);
                vmax = comps.iter().map(|c| c.v).max().unwrap_or(1);
                if comps.iter().any(|c| hmax % c.h != 0 || vmax % c.v != 0) {
                    // Fractional upsampling ratios (3:2, ...), which libjpeg refuses too.
                    return Ok(None);
                }
                let mcux = width.div_ceil(8 * hmax);
                let mcuy = height.div_ceil(8 * vmax);
                for c in comps.iter_mut() {
                    c.dw = (width * c.h).div_ceil(hmax);
                    c.dh = (height * c.v).div_ceil(vmax);
                    c.bw = mcux * c.h;
                    c.bh = mcuy * c.v;
                    c.plane = vec![0u8; c.bw * 8 * c.bh * 8];
                }
                frame_seen = true;
            }
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => return Ok(None),
            0xDB => {
                let mut p = 0;
                while p < seg.len() {
                    let (pq, tq) = (seg[p] >> 4, (seg[p] & 15) as usize);
                    p += 1;
                    if tq > 3 {
                        return Err(bad("quantisation table id > 3"));
                    }
                    for k in 0..64 {
                        let v = if pq == 0 {
                            let v = *seg.get(p).ok_or_else(|| bad("truncated DQT"))? as u16;
                            p += 1;
                            v
                        } else {
                            let v = be16(seg, p)? as u16;
                            p += 2;
                            v
                        };
                        qt[tq][ZIGZAG[k]] = v;
                    }
                }
            }
            0xC4 => {
                let mut p = 0;
                while p < seg.len() {
                    if p + 17 > seg.len() {
                        return Err(bad("truncated DHT"));
                    }
                    let (tc, th) = (seg[p] >> 4, (seg[p] & 15) as usize);
                    let mut counts = [0u8; 16];
                    counts.copy_from_slice(&seg[p + 1..p + 17]);
                    let n: usize = counts.iter().map(|&c| c as usize).sum();
                    p += 17;
                    if p + n > seg.len() || th > 3 {
                        return Err(bad("truncated DHT"));
                    }
                    let table = Huffman::new(&counts, seg[p..p + n].to_vec())?;
                    p += n;
                    if tc == 0 {
                        dc_tables[th] = Some(table);
                    } else {
                        ac_tables[th] = Some(table);
                    }
                }
            }
            0xDD => {
                restart_interval = be16(seg, 0)?;
            }
            0xE0 if seg.starts_with(b"JFIF\0") => jfif = true,
            0xEE if seg.starts_with(b"Adobe") && seg.len() >= 12 => adobe_transform = Some(seg[11]),
            0xDA => {
                if !frame_seen {
                    return Err(bad("scan before frame header"));
                }
                let ns = *seg.first().ok_or_else(|| bad("empty SOS"))? as usize;
                if seg.len() < 1 + 2 * ns + 3 || ns == 0 {
                    return Err(bad("truncated SOS"));
                }
                let mut scomps = Vec::with_capacity(ns);
                for k in 0..ns {
                    let id = seg[1 + 2 * k];
                    let t = seg[2 + 2 * k];
                    let ci = comps
                        .iter()
                        .position(|c| c.id == id)
                        .ok_or_else(|| bad("scan names an unknown component"))?;
                    comps[ci].dc_table = (t >> 4) as usize & 3;
                    comps[ci].ac_table = (t & 15) as usize & 3;
                    scomps.push(ci);
                }
                let ss = seg[1 + 2 * ns];
                let se = seg[2 + 2 * ns];
                if ss != 0 || se != 63 {
                    return Ok(None);
                }
                let end = decode_scan(
                    data,
                    i + len,
                    &mut comps,
                    &scomps,
                    &qt,
                    &dc_tables,
                    &ac_tables,
                    restart_interval,
                    (width, height, hmax, vmax),
                )?;
                i = end;
                continue;
            }
            _ => {}
        }
        i += len;
    }
    if !frame_seen {
        return Err(bad("no frame header"));
    }
    // libjpeg's order (`default_decompress_parms`): a JFIF marker means YCbCr, then an Adobe marker's
    // transform (0: RGB), then the component ids 'R', 'G', 'B'; anything else is YCbCr.
    let rgb_direct = comps.len() == 3
        && !jfif
        && match adobe_transform {
            Some(t) => t == 0,
            None => comps.iter().map(|c| c.id).eq(*b"RGB"),
        };
    Ok(Some(to_rgb(&comps, width, height, hmax, vmax, rgb_direct)))
}

#[allow(clippy::too_many_arguments)]
fn decode_scan(
    data: &[u8],
    start: usize,
    comps: &mut [Component],
    scomps: &[usize],
    qt: &[[u16; 64]; 4],
    dc_tables: &[Option<Huffman>; 4],
    ac_tables: &[Option<Huffman>; 4],
    restart_interval: usize,
    (width, height, hmax, vmax): (usize, usize, usize, usize),
) -> Result<usize> {
    let mut bits = Bits::new(data, start);
    for &ci in scomps {
        comps[ci].pred = 0;
        if dc_tables[comps[ci].dc_table].is_none() || ac_tables[comps[ci].ac_table].is_none() {
            return Err(bad("scan uses an undefined Huffman table"));
        }
    }
    let mut coef = [0i32; 64];
    let mut decode_block =
        |bits: &mut Bits, c: &mut Component, bx: usize, by: usize| -> Result<()> {
            let dc = dc_tables[c.dc_table].as_ref().expect("checked");
            let ac = ac_tables[c.ac_table].as_ref().expect("checked");
            coef.fill(0);
            let t = bits.decode(dc)?;
            if t > 16 {
                return Err(bad("DC magnitude out of range"));
            }
            c.pred += bits.receive_extend(t);
            // libjpeg keeps coefficients as 16-bit JCOEF.
            coef[0] = c.pred as i16 as i32;
            let mut k = 1;
            while k < 64 {
                let rs = bits.decode(ac)?;
                let (r, s) = ((rs >> 4) as usize, rs & 15);
                if s == 0 {
                    if r == 15 {
                        k += 16;
                        continue;
                    }
                    break;
                }
                k += r;
                if k > 63 {
                    break;
                }
                coef[ZIGZAG[k]] = bits.receive_extend(s) as i16 as i32;
                k += 1;
            }
            let stride = c.bw * 8;
            let off = by * 8 * stride + bx * 8;
            idct_islow(&coef, &qt[c.tq], &mut c.plane[off..], stride);
            Ok(())
        };
    let mut mcus_left = restart_interval;
    let restart = |bits: &mut Bits, comps: &mut [Component], mcus_left: &mut usize| {
        if restart_interval > 0 {
            if *mcus_left == 0 {
                bits.restart();
                for &ci in scomps {
                    comps[ci].pred = 0;
                }
                *mcus_left = restart_interval;
            }
            *mcus_left -= 1;
        }
    };
    if scomps.len() == 1 {
        // Non-interleaved: the component's own block grid, real size only.
        let ci = scomps[0];
        let (nbx, nby) = (comps[ci].dw.div_ceil(8), comps[ci].dh.div_ceil(8));
        for by in 0..nby {
            for bx in 0..nbx {
                restart(&mut bits, comps, &mut mcus_left);
                decode_block(&mut bits, &mut comps[ci], bx, by)?;
            }
        }
    } else {
        let mcux = width.div_ceil(8 * hmax);
        let mcuy = height.div_ceil(8 * vmax);
        for my in 0..mcuy {
            for mx in 0..mcux {
                restart(&mut bits, comps, &mut mcus_left);
                for &ci in scomps {
                    let (h, v) = (comps[ci].h, comps[ci].v);
                    for yy in 0..v {
                        for xx in 0..h {
                            decode_block(&mut bits, &mut comps[ci], mx * h + xx, my * v + yy)?;
                        }
                    }
                }
            }
        }
    }
    // Resume marker parsing where the entropy-coded data ended.
    let mut p = bits.pos;
    while p + 1 < data.len()
        && !(data[p] == 0xFF && data[p + 1] != 0 && !(0xD0..=0xD7).contains(&data[p + 1]))
    {
        p += 1;
    }
    Ok(p)
}

/// Upsamples one component to full size (rows `0..height`, `width` columns) as libjpeg-turbo's `jdsample.c`.
fn upsample(c: &Component, hmax: usize, vmax: usize, width: usize, height: usize) -> Vec<u8> {
    let stride = c.bw * 8;
    // Row `r` of the component with libjpeg's context rules: above the top = row 0, below the real
    // bottom = the last real row.
    let row = |r: isize| -> &[u8] {
        let r = r.clamp(0, c.dh as isize - 1) as usize;
        &c.plane[r * stride..r * stride + c.dw]
    };
    let (hx, vx) = (hmax / c.h.max(1), vmax / c.v.max(1));
    let mut out = vec![0u8; width * height];
    let dw = c.dw;
    let fancy_ok = dw > 2;
    let mut tmp = vec![0u8; dw * hx + 2];
    for y in 0..height {
        let o = &mut out[y * width..(y + 1) * width];
        match (hx, vx) {
            (1, 1) => o.copy_from_slice(&row(y as isize)[..width]),
            (2, 1) if fancy_ok => {
                h2v1_fancy(row(y as isize), &mut tmp[..dw * 2]);
                o.copy_from_slice(&tmp[..width]);
            }
            (2, 2) if fancy_ok => {
                let inrow = (y / 2) as isize;
                let other = if y % 2 == 0 { inrow - 1 } else { inrow + 1 };
                h2v2_fancy(row(inrow), row(other), &mut tmp[..dw * 2]);
                o.copy_from_slice(&tmp[..width]);
            }
            (1, 2) => {
                let inrow = (y / 2) as isize;
                let (other, bias) = if y % 2 == 0 {
                    (inrow - 1, 1)
                } else {
                    (inrow + 1, 2)
                };
                let (r0, r1) = (row(inrow), row(other));
                for x in 0..width {
                    o[x] = ((r0[x] as u32 * 3 + r1[x] as u32 + bias) >> 2) as u8;
                }
            }
            _ => {
                let r = row((y / vx) as isize);
                for x in 0..width {
                    o[x] = r[x / hx];
                }
            }
        }
    }
    out
}

/// `h2v1_fancy_upsample`: 3/4 nearer + 1/4 further, alternating rounding.
fn h2v1_fancy(inp: &[u8], out: &mut [u8]) {
    let n = inp.len();
    let g = |i: usize| inp[i] as u32;
    out[0] = inp[0];
    out[1] = ((g(0) * 3 + g(1) + 2) >> 2) as u8;
    for i in 1..n - 1 {
        let v = g(i) * 3;
        out[2 * i] = ((v + g(i - 1) + 1) >> 2) as u8;
        out[2 * i + 1] = ((v + g(i + 1) + 2) >> 2) as u8;
    }
    out[2 * n - 2] = ((g(n - 1) * 3 + g(n - 2) + 1) >> 2) as u8;
    out[2 * n - 1] = inp[n - 1];
}

/// `h2v2_fancy_upsample`: triangle filter over the nearest and the next-nearest input row.
fn h2v2_fancy(near: &[u8], far: &[u8], out: &mut [u8]) {
    let n = near.len();
    let col = |i: usize| near[i] as u32 * 3 + far[i] as u32;
    let mut this = col(0);
    let mut next = col(1);
    out[0] = ((this * 4 + 8) >> 4) as u8;
    out[1] = ((this * 3 + next + 7) >> 4) as u8;
    let mut last = this;
    this = next;
    for i in 1..n - 1 {
        next = col(i + 1);
        out[2 * i] = ((this * 3 + last + 8) >> 4) as u8;
        out[2 * i + 1] = ((this * 3 + next + 7) >> 4) as u8;
        last = this;
        this = next;
    }
    out[2 * n - 2] = ((this * 3 + last + 8) >> 4) as u8;
    out[2 * n - 1] = ((this * 4 + 7) >> 4) as u8;
}

/// `jdcolor.c` fixed-point YCbCr -> RGB (16 fractional bits), or copies for grayscale / RGB JPEGs.
fn to_rgb(
    comps: &[Component],
    width: usize,
    height: usize,
    hmax: usize,
    vmax: usize,
    rgb_direct: bool,
) -> RgbImage {
    let planes: Vec<Vec<u8>> = comps
        .iter()
        .map(|c| upsample(c, hmax, vmax, width, height))
        .collect();
    let mut out = vec![0u8; width * height * 3];
    if planes.len() == 1 {
        for (o, &v) in out.chunks_exact_mut(3).zip(&planes[0]) {
            o.fill(v);
        }
    } else if rgb_direct {
        for (i, o) in out.chunks_exact_mut(3).enumerate() {
            o.copy_from_slice(&[planes[0][i], planes[1][i], planes[2][i]]);
        }
    } else {
        const SCALEBITS: i32 = 16;
        const ONE_HALF: i32 = 1 << (SCALEBITS - 1);
        let fix = |x: f64| (x * (1 << SCALEBITS) as f64 + 0.5) as i32;
        let mut cr_r = [0i32; 256];
        let mut cb_b = [0i32; 256];
        let mut cr_g = [0i32; 256];
        let mut cb_g = [0i32; 256];
        for i in 0..256 {
            let x = i as i32 - 128;
            cr_r[i] = (fix(1.40200) * x + ONE_HALF) >> SCALEBITS;
            cb_b[i] = (fix(1.77200) * x + ONE_HALF) >> SCALEBITS;
            cr_g[i] = -fix(0.71414) * x;
            cb_g[i] = -fix(0.34414) * x + ONE_HALF;
        }
        let clamp = |v: i32| v.clamp(0, 255) as u8;
        for (i, o) in out.chunks_exact_mut(3).enumerate() {
            let y = planes[0][i] as i32;
            let cb = planes[1][i] as usize;
            let cr = planes[2][i] as usize;
            o[0] = clamp(y + cr_r[cr]);
            o[1] = clamp(y + ((cb_g[cb] + cr_g[cr]) >> SCALEBITS));
            o[2] = clamp(y + cb_b[cb]);
        }
    }
    RgbImage::from_raw(width as u32, height as u32, out).expect("buffer size")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idct_dc_only_is_flat() {
        // DC 8 with quantiser 2: dequantised 16, pass 1 -> 64, pass 2 -> (64 + 16) >> 5 = 2, + 128 = 130.
        let mut coef = [0i32; 64];
        coef[0] = 8;
        let q = [2u16; 64];
        let mut out = [0u8; 64];
        idct_islow(&coef, &q, &mut out, 8);
        assert!(out.iter().all(|&v| v == 130), "{out:?}");
    }

    #[test]
    fn range_limit_matches_libjpeg_table() {
        assert_eq!(idct_limit(0), 128);
        assert_eq!(idct_limit(127), 255);
        assert_eq!(idct_limit(300), 255);
        assert_eq!(idct_limit(-128), 0);
        assert_eq!(idct_limit(-1), 127);
        assert_eq!(idct_limit(-300), 0);
    }

    #[test]
    fn fancy_upsampling_by_hand() {
        // h2v1 of [0, 100, 200]: 0, (0*3 + 100 + 2) >> 2 = 25, (300 + 0 + 1) >> 2 = 75,
        // (300 + 200 + 2) >> 2 = 125, (600 + 100 + 1) >> 2 = 175, 200.
        let mut out = [0u8; 6];
        h2v1_fancy(&[0, 100, 200], &mut out);
        assert_eq!(out, [0, 25, 75, 125, 175, 200]);
        // h2v2 with the far row equal to the near row reduces to h2v1 with the 4-bit rounding.
        let mut out = [0u8; 6];
        h2v2_fancy(&[0, 100, 200], &[0, 100, 200], &mut out);
        // col sums 0, 400, 800: (0 + 8) >> 4 = 0, (0 + 400 + 7) >> 4 = 25, (1200 + 0 + 8) >> 4 = 75,
        // (1200 + 800 + 7) >> 4 = 125, (2400 + 400 + 8) >> 4 = 175, (3200 + 7) >> 4 = 200.
        assert_eq!(out, [0, 25, 75, 125, 175, 200]);
    }

    #[test]
    fn rejects_non_jpeg() {
        assert!(decode_rgb(b"\x89PNG....").is_err());
    }
}
