//! What every fuzz target checks besides "no panic": how much memory a reader holds at once, and that
//! its errors name the place (docs/fuzz.md).
//!
//! - **Allocation.** A counting global allocator records the most bytes live at once while a reader runs
//!   ([`within`]). The bound is linear in the input: `per_byte * input_len + constant` ([`TEXT`],
//!   [`IMAGE`]). A reader that sizes a table by a value written in the file (a frame number, an image
//!   size) instead of by what the file holds breaks it with a few bytes of input.
//! - **Errors.** Text readers are fed the file name [`PATH`]; an error must render as
//!   `fuzz.txt:LINE: ...` with `LINE` a line of the input, or, for the errors a reader documents as
//!   whole-file ones, `fuzz.txt: <one of the listed messages>` ([`check_error`]).

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// The system allocator, counting the bytes live and the most live at once.
pub struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

#[inline]
fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Relaxed) + by;
    PEAK.fetch_max(now, Relaxed);
}

// SAFETY: every call is forwarded to `System` unchanged; only counters are updated besides.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            // Counted as the system may do it: the new block allocated while the old one is still held.
            grew(new_size);
            LIVE.fetch_sub(layout.size(), Relaxed);
        }
        p
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The most bytes a reader may hold at once for an input of `len` bytes: `per_byte * len + constant`.
#[derive(Debug, Clone, Copy)]
pub struct Bound {
    /// Bytes per input byte.
    pub per_byte: usize,
    /// Bytes whatever the input.
    pub constant: usize,
}

/// Text readers: rows of up to ~100 bytes each from lines of at least 12 bytes, a growing `Vec` of them
/// (twice its length while it grows), the text itself and the grouping tables (detections): well under
/// 128 bytes per input byte; 64 KiB for the small fixed tables (field arrays, error messages).
pub const TEXT: Bound = Bound {
    per_byte: 128,
    constant: 64 << 10,
};

/// The TOML parser (`toml` crate) holds about 70 KB in its error path whatever the input (measured: a
/// 66-byte table header of empty keys), and one block of about 300 KB for nested inline tables (found by
/// the fuzzer: 326,880 bytes at once for a 403-byte file, 332,688 for 467 bytes, 341,936 for 595: linear at
/// under 100 bytes per input byte above a constant); otherwise as [`TEXT`].
pub const TOML: Bound = Bound {
    per_byte: 128,
    constant: 512 << 10,
};

/// Image decoders: the decoded image and its RGB copy. PNG's deflate expands at most 1032-fold and a
/// JPEG needs at least 2 bits per 8x8 block, so a file of `len` bytes holds at most `1032 * len` pixels,
/// counted in whole 32 x 32 blocks (`io::frames` refuses files that declare more; the JPEG decoder
/// likewise, in plane bytes); at most 8 bytes per decoded pixel (16-bit RGBA, or a JPEG's coefficients)
/// plus its 3-byte RGB copy stays under `1032 * 11 * len`, and 4 MiB covers the decoders' fixed tables
/// and the images small enough to pass whatever their size.
pub const IMAGE: Bound = Bound {
    per_byte: 1032 * 11,
    constant: 4 << 20,
};

/// Runs `f` and returns its result with the most bytes that were live at once during it beyond those
/// live before (the result itself included).
pub fn measured<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let base = LIVE.load(Relaxed);
    PEAK.store(base, Relaxed);
    let r = f();
    let peak = PEAK.load(Relaxed);
    (r, peak.saturating_sub(base))
}

/// Whether `FUZZ_PEAK` is set: then every measurement is printed (`peak BYTES len LEN`), to see how close
/// a corpus comes to the bounds (`fuzz/target/.../mot_gt fuzz/corpus/mot_gt/*`).
fn report_peaks() -> bool {
    static REPORT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *REPORT.get_or_init(|| std::env::var_os("FUZZ_PEAK").is_some())
}

/// Runs `f` on an input of `len` bytes and panics if it held more than `bound` allows at once.
pub fn within<R>(bound: Bound, len: usize, f: impl FnOnce() -> R) -> R {
    let report = report_peaks();
    let (r, peak) = measured(f);
    if report {
        eprintln!("peak {peak} len {len}");
    }
    let limit = bound.per_byte * len + bound.constant;
    assert!(
        peak <= limit,
        "allocated {peak} bytes at once for an input of {len} bytes (bound {limit} = {} * len + {})",
        bound.per_byte,
        bound.constant
    );
    r
}

/// The file name text readers are given, so that errors can be checked for it.
pub const PATH: &str = "fuzz.txt";

/// [`PATH`] as a path.
pub fn path() -> &'static Path {
    Path::new(PATH)
}

/// The input converted as every text reader converts a file's bytes (`kestrel::io::text_from_bytes`).
pub fn text(data: &[u8]) -> kestrel::Result<String> {
    kestrel::io::text_from_bytes(data.to_vec(), path())
}

/// The input's text after a successful parse (which implies valid UTF-8), byte-order mark dropped.
pub fn as_text(data: &[u8]) -> &str {
    let s = std::str::from_utf8(data).expect("a reader accepted non-UTF-8 input");
    s.strip_prefix('\u{feff}').unwrap_or(s)
}

/// Lines as the readers number them: split on `\n`, so `n` newlines make `n + 1` lines.
pub fn line_count(data: &[u8]) -> usize {
    data.iter().filter(|&&b| b == b'\n').count() + 1
}

/// Lines that are not blank (only spaces and tabs after one trailing `\r`): each must become a row or
/// an error, never be dropped silently.
pub fn nonblank_lines(text: &str) -> usize {
    text.split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .filter(|l| !l.bytes().all(|b| b == b' ' || b == b'\t'))
        .count()
}

/// Checks that `err` names a line of the input (`fuzz.txt:LINE: message`, `LINE` in
/// `1..=line_count(data)`), or is one of the reader's whole-file errors: `fuzz.txt: M` with `M` starting
/// with one of `whole_file`.
pub fn check_error(err: &kestrel::Error, data: &[u8], whole_file: &[&str]) {
    let msg = err.to_string();
    let Some(rest) = msg.strip_prefix(PATH) else {
        panic!("error does not name the file: {msg}");
    };
    if let Some(r) = rest.strip_prefix(": ") {
        assert!(
            whole_file.iter().any(|w| r.starts_with(w)),
            "an error naming no line, and not one of this reader's whole-file errors {whole_file:?}: {msg}"
        );
    } else if let Some(r) = rest.strip_prefix(':') {
        let (num, tail) = r
            .split_once(':')
            .unwrap_or_else(|| panic!("no `:` after the line number: {msg}"));
        let line: usize = num
            .parse()
            .unwrap_or_else(|_| panic!("not a line number: {msg}"));
        let lines = line_count(data);
        assert!(
            (1..=lines).contains(&line),
            "line {line} is not a line of the {lines}-line input: {msg}"
        );
        assert!(
            tail.starts_with(' ') && tail.len() > 1,
            "no message after the line: {msg}"
        );
    } else {
        panic!("the file name is not followed by `:LINE:` or `: `: {msg}");
    }
}

/// Checks that a box has finite corners.
pub fn check_finite(b: &kestrel::BBox) {
    assert!(
        b.xyxy().iter().all(|v| v.is_finite()),
        "non-finite box {b:?}"
    );
}

/// Checks that a box has finite corners in order (`x2 >= x1`, `y2 >= y1`).
pub fn check_ordered(b: &kestrel::BBox) {
    check_finite(b);
    assert!(
        b.x2 >= b.x1 && b.y2 >= b.y1,
        "box with corners out of order {b:?}"
    );
}
