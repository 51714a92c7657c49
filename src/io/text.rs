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
pub(crate) fn split_fields<'a>(line: &'a str, out: &mut [&'a str; MAX_FIELDS]) -> usize {
    let mut n = 0;
    let mut push = |f: &'a str| {
        if n < MAX_FIELDS {
            out[n] = f;
        }
        n += 1;
    };
    if line.contains(',') {
        let trimmed = line.trim_end();
        let trimmed = trimmed.strip_suffix(',').unwrap_or(trimmed);
        for f in trimmed.split(',') {
            push(f.trim());
        }
    } else {
        for f in line.split([' ', '\t']).filter(|f| !f.is_empty()) {
            push(f);
        }
    }
    n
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
        s.parse::<f64>().map_err(|_| self.err(field, "a number", s))
    }

    /// A finite number.
    #[inline]
    pub fn finite(&self, field: &str, s: &str) -> Result<f64> {
        match s.parse::<f64>() {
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
        match s.parse::<f64>() {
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
