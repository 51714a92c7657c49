//! Self-contained HTML reports: one `report.html` with its tables, plots (inline SVG or base64 PNG) and an
//! animated preview (base64 JPEG frames played by a few lines of script), so it opens from disk in any
//! browser with nothing beside it.
//!
//! The page marks itself when its script ran (`<body data-report-ready="1">`) and records script errors
//! (`data-report-error`), which `scripts/report-screenshot.sh` checks in headless Chromium.
//!
//! ```
//! use kestrel::viz::report::{Block, Report, Table};
//! let mut r = Report::new("Results");
//! r.push(Block::Paragraph("Look-back on a synthetic scene.".into()));
//! r.push(Block::Table(Table {
//!     caption: "Sweep".into(),
//!     headers: vec!["skip".into(), "latency (ms)".into()],
//!     rows: vec![vec!["0".into(), "20.3".into()], vec!["1".into(), "10.6".into()]],
//!     group_column: None,
//! }));
//! let html = r.to_html();
//! assert!(html.starts_with("<!DOCTYPE html>") && html.contains("<td class=\"num\">10.6</td>"));
//! ```

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic_bytes;
use image::RgbImage;
use std::fmt::Write as _;
use std::path::Path;

/// A table of text cells; cells that parse as numbers are right-aligned.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Caption above the table.
    pub caption: String,
    /// Column headers.
    pub headers: Vec<String>,
    /// Rows of cells (each as long as `headers`).
    pub rows: Vec<Vec<String>>,
    /// A column whose value groups rows (for example the mode): a rule separates the groups.
    pub group_column: Option<usize>,
}

/// An animated preview: JPEG frames played in a loop with play/pause and a slider.
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    /// Caption under the player.
    pub caption: String,
    /// Playback rate.
    pub fps: f64,
    /// JPEG-encoded frames.
    pub frames: Vec<Vec<u8>>,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
}

impl Animation {
    /// Encodes `frames` as JPEG (quality 1..=100), scaled down to at most `max_width` pixels wide.
    pub fn from_frames(
        caption: &str,
        frames: &[RgbImage],
        fps: f64,
        max_width: u32,
        quality: u8,
    ) -> Result<Animation> {
        let first = frames
            .first()
            .ok_or_else(|| Error::config("an animation needs at least one frame"))?;
        let (w, h) = first.dimensions();
        let (tw, th) = if w > max_width && max_width > 0 {
            (
                max_width,
                ((h as u64 * max_width as u64) / w as u64).max(1) as u32,
            )
        } else {
            (w, h)
        };
        let mut out = Vec::with_capacity(frames.len());
        for (i, f) in frames.iter().enumerate() {
            if f.dimensions() != (w, h) {
                return Err(Error::config(format!(
                    "animation frame {} is {}x{}, the first is {w}x{h}",
                    i + 1,
                    f.width(),
                    f.height()
                )));
            }
            let scaled;
            let img = if (tw, th) != (w, h) {
                scaled = image::imageops::resize(f, tw, th, image::imageops::FilterType::Triangle);
                &scaled
            } else {
                f
            };
            out.push(crate::scene::encode(
                img,
                crate::scene::FrameFormat::Jpeg,
                quality.clamp(1, 100),
            )?);
        }
        Ok(Animation {
            caption: caption.to_string(),
            fps,
            frames: out,
            width: tw,
            height: th,
        })
    }
}

/// One piece of a report, in page order.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A section heading.
    Heading(String),
    /// A paragraph of plain text.
    Paragraph(String),
    /// Preformatted text (commands, configuration).
    Code(String),
    /// A table.
    Table(Table),
    /// An inline SVG document (for example from [`Plot::to_svg`](super::plot::Plot::to_svg)) with a caption.
    Svg {
        /// Caption under the figure.
        caption: String,
        /// The SVG document.
        svg: String,
    },
    /// A PNG image, inlined as base64, with a caption.
    Png {
        /// Caption under the figure.
        caption: String,
        /// PNG bytes.
        bytes: Vec<u8>,
    },
    /// An animated preview.
    Animation(Animation),
    /// Links to files beside the report (raw JSON, video): `(label, relative path)`.
    Links(Vec<(String, String)>),
}

/// A whole report.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    /// Page title and top heading.
    pub title: String,
    /// The content.
    pub blocks: Vec<Block>,
}

/// Escapes text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn is_number(s: &str) -> bool {
    let t = s.trim().trim_end_matches('%').trim_end_matches('x');
    !t.is_empty() && t.parse::<f64>().is_ok()
}

const STYLE: &str = r#"
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1320px;
       padding: 24px; color: #1d2330; background: #fafbfc; line-height: 1.45; }
h1 { font-size: 1.7em; margin-bottom: 0.2em; } h2 { margin-top: 1.6em; border-bottom: 1px solid #dde; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; background: #fff; }
caption { text-align: left; font-weight: 600; padding: 4px 0; }
th, td { padding: 3px 10px; border-bottom: 1px solid #e6e8ee; }
th { background: #eef1f6; position: sticky; top: 0; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; font-family: ui-monospace, monospace; }
tr.group td { border-top: 2px solid #9aa3b5; }
figure { margin: 1em 0; background: #fff; padding: 8px; border: 1px solid #e6e8ee; display: inline-block;
         vertical-align: top; }
figure.plot { box-sizing: border-box; width: 100%; margin: 6px 0; }
figure svg, figure img { max-width: 100%; height: auto; display: block; }
figcaption { font-size: 0.9em; color: #556; margin-top: 4px; }
pre { background: #1d2330; color: #e8ecf4; padding: 10px 14px; overflow-x: auto; border-radius: 4px; }
.player { display: flex; gap: 10px; align-items: center; margin-top: 6px; font-size: 0.9em; }
.player input { flex: 1; }
"#;

const SCRIPT: &str = r#"
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-report-error', String(e.message || e));
});
document.querySelectorAll('figure.anim').forEach(function (fig) {
  var frames = JSON.parse(fig.querySelector('script[type="application/json"]').textContent);
  var img = fig.querySelector('img'), slider = fig.querySelector('input'),
      button = fig.querySelector('button'), label = fig.querySelector('.count');
  var fps = parseFloat(fig.getAttribute('data-fps')) || 10, i = 0, timer = null;
  slider.max = frames.length - 1;
  function show(k) {
    i = (k + frames.length) % frames.length;
    img.src = 'data:image/jpeg;base64,' + frames[i];
    slider.value = i;
    label.textContent = 'frame ' + (i + 1) + ' / ' + frames.length;
  }
  function play() { timer = setInterval(function () { show(i + 1); }, 1000 / fps); button.textContent = 'Pause'; }
  function pause() { clearInterval(timer); timer = null; button.textContent = 'Play'; }
  button.addEventListener('click', function () { timer ? pause() : play(); });
  slider.addEventListener('input', function () { pause(); show(parseInt(slider.value, 10)); });
  show(0);
  play();
});
document.body.setAttribute('data-report-ready', '1');
"#;

impl Report {
    /// An empty report.
    pub fn new(title: &str) -> Self {
        Report {
            title: title.to_string(),
            blocks: Vec::new(),
        }
    }

    /// Appends a block.
    pub fn push(&mut self, block: Block) -> &mut Self {
        self.blocks.push(block);
        self
    }

    /// The whole page.
    pub fn to_html(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
            escape(&self.title),
            escape(&self.title)
        );
        let mut anim = 0;
        for b in &self.blocks {
            match b {
                Block::Heading(t) => {
                    let _ = writeln!(h, "<h2>{}</h2>", escape(t));
                }
                Block::Paragraph(t) => {
                    let _ = writeln!(h, "<p>{}</p>", escape(t));
                }
                Block::Code(t) => {
                    let _ = writeln!(h, "<pre>{}</pre>", escape(t));
                }
                Block::Table(t) => table_html(&mut h, t),
                Block::Svg { caption, svg } => {
                    // Inline SVG must not carry an XML declaration.
                    let body = match svg.find("<svg") {
                        Some(i) => &svg[i..],
                        None => svg.as_str(),
                    };
                    let _ = writeln!(
                        h,
                        "<figure class=\"plot\">{body}<figcaption>{}</figcaption></figure>",
                        escape(caption)
                    );
                }
                Block::Png { caption, bytes } => {
                    let _ = writeln!(
                        h,
                        "<figure><img alt=\"{c}\" src=\"data:image/png;base64,{}\"><figcaption>{c}</figcaption></figure>",
                        super::base64(bytes),
                        c = escape(caption)
                    );
                }
                Block::Animation(a) => {
                    anim += 1;
                    let first = a
                        .frames
                        .first()
                        .map(|f| super::base64(f))
                        .unwrap_or_default();
                    let _ = write!(
                        h,
                        "<figure class=\"anim\" id=\"anim{anim}\" data-fps=\"{}\">\
                         <img alt=\"{c}\" width=\"{}\" height=\"{}\" src=\"data:image/jpeg;base64,{first}\">\
                         <div class=\"player\"><button type=\"button\">Pause</button>\
                         <input type=\"range\" min=\"0\" max=\"0\" value=\"0\" aria-label=\"frame\">\
                         <span class=\"count\"></span></div>\n<script type=\"application/json\">[",
                        a.fps,
                        a.width,
                        a.height,
                        c = escape(&a.caption)
                    );
                    for (i, f) in a.frames.iter().enumerate() {
                        if i > 0 {
                            h.push(',');
                        }
                        // base64 has no characters that need escaping inside a JSON string or a script.
                        let _ = write!(h, "\"{}\"", super::base64(f));
                    }
                    let _ = writeln!(
                        h,
                        "]</script><figcaption>{}</figcaption></figure>",
                        escape(&a.caption)
                    );
                }
                Block::Links(links) => {
                    h.push_str("<ul>\n");
                    for (label, href) in links {
                        let _ = writeln!(
                            h,
                            "<li><a href=\"{}\">{}</a></li>",
                            escape(href),
                            escape(label)
                        );
                    }
                    h.push_str("</ul>\n");
                }
            }
        }
        let _ = write!(h, "<script>{SCRIPT}</script>\n</body>\n</html>\n");
        h
    }

    /// Writes the page to `path` (atomically).
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic_bytes(path, self.to_html().as_bytes())
    }
}

fn table_html(h: &mut String, t: &Table) {
    let _ = write!(
        h,
        "<table>\n<caption>{}</caption>\n<thead><tr>",
        escape(&t.caption)
    );
    for c in &t.headers {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr></thead>\n<tbody>\n");
    let mut prev: Option<&str> = None;
    for row in &t.rows {
        let group = t.group_column.and_then(|g| row.get(g)).map(String::as_str);
        let new_group = t.group_column.is_some() && prev.is_some() && group != prev;
        prev = group;
        h.push_str(if new_group {
            "<tr class=\"group\">"
        } else {
            "<tr>"
        });
        for cell in row {
            if is_number(cell) {
                let _ = write!(h, "<td class=\"num\">{}</td>", escape(cell));
            } else {
                let _ = write!(h, "<td>{}</td>", escape(cell));
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody>\n</table>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(
            escape("<a href=\"x\">&'</a>"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;&lt;/a&gt;"
        );
    }

    #[test]
    fn groups_and_numbers() {
        let t = Table {
            caption: "c".into(),
            headers: vec!["mode".into(), "v".into()],
            rows: vec![
                vec!["a".into(), "1.5".into()],
                vec!["a".into(), "2".into()],
                vec!["b".into(), "n/a".into()],
            ],
            group_column: Some(0),
        };
        let mut h = String::new();
        table_html(&mut h, &t);
        assert_eq!(h.matches("<tr class=\"group\">").count(), 1);
        assert!(h.contains("<td class=\"num\">1.5</td>"));
        assert!(h.contains("<td>n/a</td>"));
    }

    #[test]
    fn animation_scales_and_encodes() {
        let frames = vec![RgbImage::new(200, 100); 3];
        let a = Animation::from_frames("x", &frames, 10.0, 100, 80).unwrap();
        assert_eq!((a.width, a.height, a.frames.len()), (100, 50, 3));
        assert_eq!(&a.frames[0][..2], &[0xFF, 0xD8]);
        let mut r = Report::new("t");
        r.push(Block::Animation(a));
        let html = r.to_html();
        assert!(html.contains("class=\"anim\"") && html.contains("data-fps=\"10\""));
    }
}
