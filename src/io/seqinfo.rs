//! MOTChallenge `seqinfo.ini`: name, image folder, frame rate, length and image size of a sequence.
//!
//! ```text
//! [Sequence]
//! name=MOT17-02-FRCNN
//! imDir=img1
//! frameRate=30
//! seqLength=600
//! imWidth=1920
//! imHeight=1080
//! imExt=.jpg
//! ```
//!
//! Read like Python's `configparser` reads it (TrackEval uses that): keys are case-insensitive, `=` or
//! `:` separate key and value, white space around both is ignored, lines starting with `#` or `;` are
//! comments, and only the `[Sequence]` section is used. All seven keys are required; other keys are
//! ignored (but named in the error if a required key is missing, to catch typos).
//!
//! ```
//! use kestrel::io::seqinfo::SeqInfo;
//! use std::path::Path;
//! let text = "[Sequence]\nname=S\nimDir=img1\nframeRate=25\nseqLength=10\nimWidth=640\nimHeight=480\nimExt=.png\n";
//! let info = SeqInfo::parse(text, Path::new("seqinfo.ini")).unwrap();
//! assert_eq!((info.frame_rate, info.seq_length, info.im_ext.as_str()), (25.0, 10, ".png"));
//! assert_eq!(info.to_ini(), text);
//! ```

use crate::error::{Error, Location, Result};
use crate::io::atomic::write_atomic_bytes;
use crate::io::text::{LineCtx, numbered_lines, read_text};
use std::path::Path;

/// The `[Sequence]` section of a `seqinfo.ini`.
#[derive(Debug, Clone, PartialEq)]
pub struct SeqInfo {
    /// `name`: the sequence name (`MOT17-02-FRCNN`).
    pub name: String,
    /// `imDir`: the image folder, relative to the sequence folder (`img1`).
    pub im_dir: String,
    /// `frameRate`: frames per second.
    pub frame_rate: f64,
    /// `seqLength`: number of frames; frames are numbered 1..=seq_length.
    pub seq_length: u32,
    /// `imWidth`: image width in pixels.
    pub im_width: u32,
    /// `imHeight`: image height in pixels.
    pub im_height: u32,
    /// `imExt`: image file extension with its dot (`.jpg`).
    pub im_ext: String,
}

/// The keys, in the order the official files list them.
const KEYS: [&str; 7] = [
    "name",
    "imDir",
    "frameRate",
    "seqLength",
    "imWidth",
    "imHeight",
    "imExt",
];

impl SeqInfo {
    /// Reads a `seqinfo.ini`.
    pub fn read(path: &Path) -> Result<SeqInfo> {
        let text = read_text(path)?;
        Self::parse(&text, path)
    }

    /// Parses the text of a `seqinfo.ini`; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<SeqInfo> {
        let mut section_found = false;
        let mut any_section = false;
        let mut in_sequence = false;
        // Per key: (value, line).
        let mut values: [Option<(&str, usize)>; 7] = [None; 7];
        let mut unknown: Vec<String> = Vec::new();
        for (line_no, raw) in numbered_lines(text) {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
                continue;
            }
            let ctx = LineCtx {
                path,
                line: line_no,
            };
            if let Some(rest) = line.strip_prefix('[') {
                let Some(name) = rest.strip_suffix(']') else {
                    return Err(ctx.err("section", "a section header like [Sequence]", line));
                };
                in_sequence = name.trim() == "Sequence";
                any_section = true;
                section_found |= in_sequence;
                continue;
            }
            let Some(pos) = line.find(['=', ':']) else {
                return Err(ctx.err("line", "`key=value` or a [section] header", line));
            };
            if !any_section {
                // configparser's MissingSectionHeaderError.
                return Err(
                    ctx.invalid("`key=value` before any section header; expected [Sequence] first")
                );
            }
            if !in_sequence {
                continue;
            }
            let key = line[..pos].trim();
            let value = line[pos + 1..].trim();
            match KEYS.iter().position(|k| k.eq_ignore_ascii_case(key)) {
                Some(i) => {
                    if values[i].is_some() {
                        // configparser refuses duplicate options too.
                        return Err(ctx.invalid(format!("key `{}` given twice", KEYS[i])));
                    }
                    values[i] = Some((value, line_no));
                }
                None => unknown.push(key.to_string()),
            }
        }
        if !section_found {
            return Err(Error::invalid(
                Location::file(path),
                "no [Sequence] section",
            ));
        }
        for (i, v) in values.iter().enumerate() {
            if v.is_none() {
                let hint = if unknown.is_empty() {
                    String::new()
                } else {
                    format!(" (unknown keys present: {})", unknown.join(", "))
                };
                return Err(Error::invalid(
                    Location::file(path),
                    format!("[Sequence] is missing the key `{}`{hint}", KEYS[i]),
                ));
            }
        }
        let get = |i: usize| values[i].expect("checked above");
        let positive_u32 = |i: usize, max: u32, expected: &str| -> Result<u32> {
            let (v, line) = get(i);
            let ctx = LineCtx { path, line };
            Ok(ctx.int_in(KEYS[i], v, 1, max as i64, expected)? as u32)
        };
        let text_value = |i: usize| -> Result<String> {
            let (v, line) = get(i);
            if v.is_empty() {
                return Err(LineCtx { path, line }.err(KEYS[i], "a non-empty value", v));
            }
            Ok(v.to_string())
        };
        let (fr, fr_line) = get(2);
        let frame_rate = match fr.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => v,
            _ => {
                return Err(LineCtx {
                    path,
                    line: fr_line,
                }
                .err("frameRate", "a positive number", fr));
            }
        };
        Ok(SeqInfo {
            name: text_value(0)?,
            im_dir: text_value(1)?,
            frame_rate,
            seq_length: positive_u32(3, super::MAX_FRAMES, "a number of frames 1..=50000000")?,
            im_width: positive_u32(4, u32::MAX, "a positive integer")?,
            im_height: positive_u32(5, u32::MAX, "a positive integer")?,
            im_ext: text_value(6)?,
        })
    }

    /// The file's text, keys in the official order.
    pub fn to_ini(&self) -> String {
        format!(
            "[Sequence]\nname={}\nimDir={}\nframeRate={}\nseqLength={}\nimWidth={}\nimHeight={}\nimExt={}\n",
            self.name,
            self.im_dir,
            self.frame_rate,
            self.seq_length,
            self.im_width,
            self.im_height,
            self.im_ext
        )
    }

    /// Writes the file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic_bytes(path, self.to_ini().as_bytes())
    }

    /// The path of image `frame` (1-based) of a sequence in `seq_dir`: `<seq_dir>/<imDir>/<frame:06><imExt>`,
    /// the MOTChallenge naming.
    pub fn image_path(&self, seq_dir: &Path, frame: u32) -> std::path::PathBuf {
        seq_dir
            .join(&self.im_dir)
            .join(format!("{frame:06}{}", self.im_ext))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = "[Sequence]\nname=S\nimDir=img1\nframeRate=30\nseqLength=600\nimWidth=1920\nimHeight=1080\nimExt=.jpg\n\n";

    #[test]
    fn parses_the_official_layout_and_variants() {
        let p = Path::new("seqinfo.ini");
        let a = SeqInfo::parse(OK, p).unwrap();
        assert_eq!(a.seq_length, 600);
        let b = SeqInfo::parse(
            "; comment\n[Sequence]\r\nNAME = S\r\nimdir: img1\nframerate=30.0\nseqlength=600\nimwidth=1920\nimheight=1080\nimext=.jpg",
            p,
        )
        .unwrap();
        assert_eq!(a, b);
        assert_eq!(
            a.image_path(Path::new("d"), 7),
            Path::new("d/img1/000007.jpg")
        );
    }

    #[test]
    fn errors() {
        let p = Path::new("s.ini");
        let e = SeqInfo::parse(&OK.replace("seqLength=600", "seqLength=abc"), p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.ini:5: field `seqLength`: expected an integer, found \"abc\""
        );
        let e = SeqInfo::parse(&OK.replace("seqLength", "seqLenght"), p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.ini: [Sequence] is missing the key `seqLength` (unknown keys present: seqLenght)"
        );
        let e = SeqInfo::parse(&OK.replace("[Sequence]", "[Other]"), p).unwrap_err();
        assert_eq!(e.to_string(), "s.ini: no [Sequence] section");
        let e = SeqInfo::parse(&OK.replace("imWidth=1920", "imWidth 1920"), p).unwrap_err();
        assert!(e.to_string().starts_with("s.ini:6: field `line`"), "{e}");
    }
}
