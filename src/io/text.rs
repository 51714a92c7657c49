//! Shared helpers of the text readers: reading a whole file, splitting lines into fields, parsing
//! numbers with errors that name the file, line and column.
//!
//! The readers split borrowed `&str` fields out of one buffer and parse them in place, so a row costs
//! no allocation (the evaluation parses files of 200k+ rows and must be much faster than TrackEval).

use crate::error::{Error, Location, Result};
use std::path::Path;

/// Reads a text file whole. A UTF-8 byte-order mark is dropped; invalid UTF-8 is an error naming the line.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    into_text(bytes, path)
}

/// Converts file bytes to text (see [`read_text`]).
pub(crate) fn into_text(mut bytes: Vec<u8>, path: &Path) -> Result<String> {
    if bytes.starts_with(&[0xEF, 0xBB, 0xBF]) {
        bytes.drain(..3);
    }
    match String::from_utf8(bytes) {
        Ok(s) => Ok(s),
        Err(e) => {
            let valid = e.utf8_error().valid_up_to();
            let line = e.as_bytes()[..valid]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            Err(Error::invalid(
                Location::line(path, line),
                "not UTF-8 text (is this a binary file?)",
            ))
        }
    }
}

/// The lines of `text` with their 1-based numbers, `\r` of CRLF files removed.
pub(crate) fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

/// The most fields any reader here needs to see on one line (KITTI results have 18; one more lets the
/// readers report "found 19 or more" without storing an unbounded row).
pub(crate) const MAX_FIELDS: usize = 24;

/// Splits a line into fields: on commas when the line has one (spaces around the fields are trimmed),
/// otherwise on runs of spaces and tabs. A single trailing empty field (a trailing comma) is dropped, as
/// TrackEval's reader does. Returns the number of fields; at most `MAX_FIELDS` are stored, further ones
/// are counted.
///
/// The evaluation reads a million rows, and `str::split` plus `str::trim` per field was a fifth of its
/// instructions: commas are found eight bytes at a time, and a field without white space at its ends is
/// taken as it is.
pub(crate) fn split_fields<'a>(line: &'a str, out: &mut [&'a str; MAX_FIELDS]) -> usize {
    let b = line.as_bytes();
    let mut n = 0;
    let mut push = |f: &'a str| {
        if n < MAX_FIELDS {
            out[n] = f;
        }
        n += 1;
    };
    let t_end = trim_end(line).len();
    let trailing = t_end > 0 && b[t_end - 1] == b',';
    let end = t_end - usize::from(trailing);
    // The commas of b[..end], eight bytes at a time (the byte loop was most of the splitting).
    let mut start = 0;
    let mut base = 0;
    while base + 8 <= end {
        let word = u64::from_le_bytes(b[base..base + 8].try_into().expect("eight bytes"));
        let mut m = comma_bytes(word);
        while m != 0 {
            let c = base + (m.trailing_zeros() / 8) as usize;
            push(trim(&line[start..c]));
            start = c + 1;
            m &= m - 1;
        }
        base += 8;
    }
    for c in base..end {
        if b[c] == b',' {
            push(trim(&line[start..c]));
            start = c + 1;
        }
    }
    if start > 0 || trailing {
        push(trim(&line[start..end]));
        return n;
    }
    for f in line.split([' ', '\t']).filter(|f| !f.is_empty()) {
        push(f);
    }
    n
}

/// The high bit of every byte of `word` that is a comma, and no other bit (the exact form of the
/// zero-byte test: no carry crosses a byte, so no false positives next to a match).
#[inline]
fn comma_bytes(word: u64) -> u64 {
    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    let x = word ^ 0x2c2c_2c2c_2c2c_2c2c;
    !(((x & LOW7) + LOW7) | x | LOW7)
}

/// `str::trim_end`, at once when the last byte is visible ASCII (as in nearly every field).
#[inline]
fn trim_end(s: &str) -> &str {
    match s.as_bytes().last() {
        Some(&c) if c > b' ' && c < 0x80 => s,
        None => s,
        _ => s.trim_end(),
    }
}

/// `str::trim`, at once when both end bytes are visible ASCII.
#[inline]
fn trim(s: &str) -> &str {
    let t = trim_end(s);
    match t.as_bytes().first() {
        Some(&c) if c > b' ' && c < 0x80 => t,
        None => t,
        _ => t.trim_start(),
    }
}

/// Parses a decimal number as `str::parse::<f64>` does, bit for bit. The form of these files,
/// `[-+]digits[.digits]` with at most 19 digits in all, is read here; anything else (exponents, longer
/// mantissas, `nan`, `inf`, junk) goes to the standard parser.
///
/// - Up to 2^53 with at most 22 fractional digits, Clinger's fast path: the digits as an integer `m` and
///   `10^k` are both exact doubles, so the one correctly rounded division `m / 10^k` is the correctly
///   rounded value of the text, which is what the standard parser returns.
/// - Past 2^53 (17 or more significant digits, which a good part of the coordinates in results written
///   from `float32` boxes have), [`div_pow10`]: the quotient in integers, rounded once.
#[inline]
pub(crate) fn parse_f64(s: &str) -> std::result::Result<f64, std::num::ParseFloatError> {
    const POW10: [f64; 20] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19,
    ];
    let b = s.as_bytes();
    let (neg, digits) = match b.first() {
        Some(b'-') => (true, &b[1..]),
        Some(b'+') => (false, &b[1..]),
        _ => (false, b),
    };
    let (mut m, mut count, mut frac, mut dot) = (0u64, 0usize, 0usize, false);
    for &c in digits {
        match c {
            // 19 digits keep m below 10^19 < 2^64; a longer mantissa is the standard parser's.
            b'0'..=b'9' if count == 19 => return s.parse(),
            b'0'..=b'9' => {
                m = m * 10 + u64::from(c - b'0');
                count += 1;
                frac += usize::from(dot);
            }
            b'.' if !dot => dot = true,
            _ => return s.parse(),
        }
    }
    // "", "-", "." and "-." are not numbers.
    if count == 0 {
        return s.parse();
    }
    // frac <= count <= 19, and 10^19 is an exact double.
    let v = if m <= 1 << 53 {
        m as f64 / POW10[frac]
    } else {
        div_pow10(m, frac)
    };
    Ok(if neg { -v } else { v })
}

/// `m / 10^k` correctly rounded to the nearest double, ties to even, for `m > 0` and `k <= 19`.
///
/// `m * 2^s` with `s` chosen so that the integer quotient `q = floor(m * 2^s / 10^k)` has at least 55 bits
/// (`m * 2^s >= 2^(bits(m) - 1 + s)` and `10^k < 2^bits(10^k)` give `q >= 2^54`) and fits a `u128`
/// (`m * 2^s < 2^(55 + bits(10^k)) <= 2^119`). Then `m / 10^k = (q + r / 10^k) * 2^-s`: the top 53 bits of
/// `q` are the truncated significand, the next bit is the half, and the bits below it together with the
/// remainder `r` say whether the value lies above the half. The rounded significand (at most 2^53) and the
/// power of two (between 2^-117 and 2^11) are exact doubles and so is their product: the result is the
/// correctly rounded value, the standard parser's.
fn div_pow10(m: u64, k: usize) -> f64 {
    debug_assert!(m > 0 && k <= 19);
    let p = 10u64.pow(k as u32);
    let bm = 64 - m.leading_zeros();
    let bp = 64 - p.leading_zeros();
    let s = (55 + bp).saturating_sub(bm);
    let num = u128::from(m) << s;
    let q = num / u128::from(p);
    let above_q = num != q * u128::from(p);
    let drop = (128 - q.leading_zeros()) - 53;
    let mut sig = (q >> drop) as u64;
    let half = 1u128 << (drop - 1);
    let low = q & ((half << 1) - 1);
    if low > half || (low == half && (above_q || sig & 1 == 1)) {
        sig += 1;
    }
    let e = drop as i32 - s as i32;
    sig as f64 * f64::from_bits(((1023 + e) as u64) << 52)
}

/// Whether a line holds nothing but white space (such lines are skipped by every reader).
#[inline]
pub(crate) fn is_blank(line: &str) -> bool {
    line.bytes().all(|b| b == b' ' || b == b'\t')
}

/// Formats a field for an error message, shortened if very long.
fn shown(field: &str) -> String {
    if field.len() > 60 {
        let mut end = 60;
        while !field.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}...", &field[..end])
    } else {
        field.to_string()
    }
}

/// Context of one line being parsed: the file and the line number, for errors.
#[derive(Clone, Copy)]
pub(crate) struct LineCtx<'p> {
    pub path: &'p Path,
    pub line: usize,
}

impl LineCtx<'_> {
    /// An error for `field` holding `found` where `expected` was required.
    pub fn err(&self, field: &str, expected: &str, found: &str) -> Error {
        Error::parse(self.path, self.line, field, expected, shown(found))
    }

    /// A rule violation on this line.
    pub fn invalid(&self, message: impl Into<String>) -> Error {
        Error::invalid(Location::line(self.path, self.line), message)
    }

    /// Any number (NaN and infinities included: the callers decide whether they are allowed).
    #[inline]
    pub fn f64(&self, field: &str, s: &str) -> Result<f64> {
        parse_f64(s).map_err(|_| self.err(field, "a number", s))
    }

    /// A finite number.
    #[inline]
    pub fn finite(&self, field: &str, s: &str) -> Result<f64> {
        match parse_f64(s) {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(field, "a finite number", s)),
        }
    }

    /// An integer, also accepted when written as an integral decimal (`3.0`), as numpy-based tools write
    /// them and TrackEval reads them.
    #[inline]
    pub fn int(&self, field: &str, s: &str) -> Result<i64> {
        if let Ok(v) = s.parse::<i64>() {
            return Ok(v);
        }
        match parse_f64(s) {
            Ok(v) if v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15 => Ok(v as i64),
            _ => Err(self.err(field, "an integer", s)),
        }
    }

    /// An integer within `lo..=hi`; `what` describes the range in the error message.
    #[inline]
    pub fn int_in(&self, field: &str, s: &str, lo: i64, hi: i64, what: &str) -> Result<i64> {
        let v = self.int(field, s)?;
        if v < lo || v > hi {
            return Err(self.err(field, what, s));
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(line: &str) -> Vec<&str> {
        let mut buf = [""; MAX_FIELDS];
        let n = split_fields(line, &mut buf);
        buf[..n.min(MAX_FIELDS)].to_vec()
    }

    #[test]
    fn splits_commas_spaces_tabs() {
        assert_eq!(fields("1,2,3"), ["1", "2", "3"]);
        assert_eq!(fields("1, 2 ,3"), ["1", "2", "3"]);
        assert_eq!(fields("1,2,3,"), ["1", "2", "3"]);
        assert_eq!(fields("1,2,3, "), ["1", "2", "3"]);
        assert_eq!(fields("1,,3"), ["1", "", "3"]);
        assert_eq!(fields("1 2\t3  "), ["1", "2", "3"]);
        assert_eq!(fields("  1\t\t2 3"), ["1", "2", "3"]);
    }

    /// The one-pass splitter against the two-pass definition it replaced, on every line shape.
    #[test]
    fn split_fields_equals_split_and_trim() {
        fn reference(line: &str) -> Vec<&str> {
            if line.contains(',') {
                let t = line.trim_end();
                let t = t.strip_suffix(',').unwrap_or(t);
                t.split(',').map(str::trim).collect()
            } else {
                line.split([' ', '\t']).filter(|f| !f.is_empty()).collect()
            }
        }
        let mut rng = crate::rng::SplitMix64::new(3);
        let pieces = [
            "1", "-2.5", " ", "\t", ",", ",", "", "\u{a0}", "é", "\r", "x y", "123.4567", ",,",
            "\x0b",
        ];
        for _ in 0..50_000 {
            let n = rng.below(24) as usize;
            let line: String = (0..n)
                .map(|_| pieces[rng.below(pieces.len() as u64) as usize])
                .collect();
            let got = fields(&line);
            let want = reference(&line);
            assert_eq!(got, want[..want.len().min(MAX_FIELDS)], "{line:?}");
            let mut buf = [""; MAX_FIELDS];
            assert_eq!(split_fields(&line, &mut buf), want.len(), "{line:?}");
        }
        assert_eq!(fields(" 1 ,\u{a0}2\u{a0}, 3 ,"), ["1", "2", "3"]);
    }

    /// The fast path returns the standard parser's value bit for bit, and its errors.
    #[test]
    fn parse_f64_equals_the_standard_parser() {
        let mut rng = crate::rng::SplitMix64::new(9);
        let check = |t: &str| {
            let (a, b) = (parse_f64(t), t.parse::<f64>());
            match (a, b) {
                (Ok(x), Ok(y)) => assert_eq!(x.to_bits(), y.to_bits(), "{t:?}"),
                (Err(_), Err(_)) => {}
                (x, y) => panic!("{t:?}: {x:?} against {y:?}"),
            }
        };
        for t in [
            "",
            "-",
            "+",
            ".",
            "-.",
            "0",
            "-0",
            "-0.0",
            "+1",
            "1.",
            ".5",
            "1..2",
            "1.2.3",
            "1e5",
            "nan",
            "inf",
            "-1",
            "912.5",
            "0.1",
            "0.3",
            "123456789012345",
            "1234567890123456",
            "0.000000000000001",
            "9007199254740993",
            "1 ",
            "--1",
            "1-",
            "0x10",
        ] {
            check(t);
        }
        for t in [
            "9007199254740992",
            "9007199254740994",
            "9007199254740995",
            "18014398509481986",
            "18014398509481990",
            "9999999999999999999",
            "99999999999999999999",
            "1000000000000000000",
            "0000000000000000001.5",
            "00000000000000000001",
            "447.4200134277344",
            "104.32998657226562",
            "-1.0000000000000002",
            "0.9999999999999999999",
            "0.0000000000000000001",
            "1844674407370955161.5",
            "4503599627370497.5",
            "4503599627370496.5",
            "-4503599627370497.5",
        ] {
            check(t);
        }
        // Long mantissas: 16 to 20 digits with the point anywhere, exact ties between doubles (odd
        // multiples of half an ulp above 2^53), and the shortest text of float32 values as the result
        // files hold them.
        for _ in 0..300_000 {
            let digits = 16 + rng.below(5) as usize;
            let mut t: String = (0..digits)
                .map(|_| char::from(b'0' + rng.below(10) as u8))
                .collect();
            let point = rng.below(digits as u64 + 1) as usize;
            if point < digits {
                t.insert(point, '.');
            }
            check(&t);
            check(&format!("-{t}"));
            let e = 53 + rng.below(11) as u32;
            let tie = (1u64 << e) + (rng.below(1 << 20) << (e - 52)) + (1 << (e - 53));
            check(&tie.to_string());
            let point = rng.below(20) as usize;
            let mut u = tie.to_string();
            if point < u.len() {
                u.insert(u.len() - point, '.');
            }
            check(&u);
            let x = f32::from_bits(rng.below(0x7f80_0000) as u32);
            check(&format!("{}", x as f64));
            check(&format!("{}", f64::from(x) * 1000.0));
            let y = rng.below(2_000_000_000) as f32 / 1e6;
            check(&format!("{}", f64::from(y)));
        }
        for _ in 0..200_000 {
            let width = rng.below(10) as u32 + 1;
            let int = rng.below(10u64.pow(width));
            let frac_digits = rng.below(12) as usize;
            let frac = rng.below(10u64.pow(frac_digits as u32).max(1));
            let sign = ["", "-", "+"][rng.below(3) as usize];
            let t = if frac_digits == 0 {
                format!("{sign}{int}")
            } else {
                format!("{sign}{int}.{frac:0frac_digits$}")
            };
            check(&t);
        }
    }

    #[test]
    fn integers_accept_integral_decimals() {
        let ctx = LineCtx {
            path: Path::new("f.txt"),
            line: 3,
        };
        assert_eq!(ctx.int("id", "-1.0").unwrap(), -1);
        assert_eq!(ctx.int("id", "12").unwrap(), 12);
        let e = ctx.int("id", "1.5").unwrap_err().to_string();
        assert_eq!(e, "f.txt:3: field `id`: expected an integer, found \"1.5\"");
    }

    #[test]
    fn utf8_errors_name_the_line() {
        let e = into_text(b"1,2\n3,\xff\n".to_vec(), Path::new("b.txt")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "b.txt:2: not UTF-8 text (is this a binary file?)"
        );
        assert_eq!(
            into_text(b"\xEF\xBB\xBFab".to_vec(), Path::new("b")).unwrap(),
            "ab"
        );
    }
}
