//! The one progress-bar style of the commands, on standard error (indicatif draws nothing when it is not a
//! terminal): `LABEL [bar] POS/LEN UNIT  RATE/s  eta ETA  ITEM`, or without a length a spinner and the
//! elapsed time. Rates are rounded (one decimal below 10 per second, none above), so the line does not
//! flicker with digits no one reads.

use indicatif::{ProgressBar, ProgressState, ProgressStyle};

/// A bar counting `unit` (`frames`, `sequences`, `runs`) up to `len` (a spinner when `None`), labelled
/// `label`; `set_message` adds the current item (a sequence name) at the end. Hidden when `show` is false.
pub fn bar(label: &str, len: Option<u64>, unit: &str, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let template = match len {
        Some(_) => format!(
            "{{prefix}} [{{bar:40}}] {{pos}}/{{len}} {unit}  {{rate}}  eta {{eta}}  {{msg}}"
        ),
        None => format!("{{prefix}} {{spinner}} {{pos}} {unit}  {{rate}}  {{elapsed}}  {{msg}}"),
    };
    let style = ProgressStyle::with_template(&template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = w.write_str(&rate(s.per_sec()));
        })
        .progress_chars("=> ");
    let bar = match len {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::no_length(),
    };
    bar.with_style(style).with_prefix(label.to_string())
}

/// `12/s`, `3.4/s`; empty before there is a rate.
fn rate(per_sec: f64) -> String {
    if !per_sec.is_finite() || per_sec <= 0.0 {
        String::new()
    } else if per_sec < 10.0 {
        format!("{per_sec:.1}/s")
    } else {
        format!("{per_sec:.0}/s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_rounded() {
        assert_eq!(rate(1234.5678), "1235/s");
        assert_eq!(rate(9.96), "10.0/s");
        assert_eq!(rate(3.4567), "3.5/s");
        assert_eq!(rate(0.0), "");
        assert_eq!(rate(f64::INFINITY), "");
        assert!(bar("x", Some(3), "frames", false).is_hidden());
    }
}
