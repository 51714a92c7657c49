//! Tracker parameters: one definition per parameter (name, type, default, documentation), used by the
//! library's params structs, by `kestrel track --set key=value` / `--config FILE.toml`, and by
//! `--list-params`.
//!
//! Names are the reference implementations' own (`max_age`, `track_thresh`, ...). Defaults are those of the
//! reference code: SORT's `Sort.__init__`, ByteTrack's demo script, OC-SORT's `OCSort.__init__`.
//!
//! ```
//! use kestrel::trackers::params::{ByteTrackParams, Params};
//! let mut p = ByteTrackParams::default();
//! p.set("track_thresh", "0.6").unwrap();
//! assert_eq!(p.track_thresh, 0.6);
//! assert!(p.set("track_treshold", "0.6").is_err());
//! assert!(ByteTrackParams::DEFS.iter().any(|d| d.name == "match_thresh" && d.default == "0.8"));
//! ```

use crate::error::{Error, Location, Result};
use std::fmt::Write as _;
use std::path::Path;

/// The definition of one parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamDef {
    /// Name, as in the reference implementation.
    pub name: &'static str,
    /// Value type (`float`, `integer`, `bool`).
    pub kind: &'static str,
    /// Default value, as written in the source.
    pub default: &'static str,
    /// What it does.
    pub doc: &'static str,
}

/// A value type a parameter can have.
pub trait ParamValue: Sized {
    /// Type name shown in `--list-params` and errors.
    const KIND: &'static str;
    /// Parses a `--set` value.
    fn parse_str(s: &str) -> std::result::Result<Self, String>;
    /// Converts a TOML value.
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String>;
    /// The value as `--set` takes it and `--list-params` shows it.
    fn to_text(&self) -> String;
}

impl ParamValue for f64 {
    fn to_text(&self) -> String {
        self.to_string()
    }
    const KIND: &'static str = "float";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!("expected a finite number, found {s:?}")),
        }
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::Float(f) if f.is_finite() => Ok(*f),
            toml::Value::Integer(i) => Ok(*i as f64),
            other => Err(format!("expected a finite number, found {other}")),
        }
    }
}

impl ParamValue for u32 {
    fn to_text(&self) -> String {
        self.to_string()
    }
    const KIND: &'static str = "integer";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        s.trim()
            .parse::<u32>()
            .map_err(|_| format!("expected a non-negative integer, found {s:?}"))
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::Integer(i) if *i >= 0 && *i <= u32::MAX as i64 => Ok(*i as u32),
            other => Err(format!("expected a non-negative integer, found {other}")),
        }
    }
}

impl ParamValue for usize {
    fn to_text(&self) -> String {
        self.to_string()
    }
    const KIND: &'static str = "integer";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        s.trim()
            .parse::<usize>()
            .map_err(|_| format!("expected a non-negative integer, found {s:?}"))
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::Integer(i) if *i >= 0 => Ok(*i as usize),
            other => Err(format!("expected a non-negative integer, found {other}")),
        }
    }
}

impl ParamValue for i32 {
    fn to_text(&self) -> String {
        self.to_string()
    }
    const KIND: &'static str = "integer";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        s.trim()
            .parse::<i32>()
            .map_err(|_| format!("expected an integer, found {s:?}"))
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::Integer(i) if i32::try_from(*i).is_ok() => Ok(*i as i32),
            other => Err(format!("expected an integer, found {other}")),
        }
    }
}

/// An optional limit: a number, or `none` / `off` for no limit.
impl ParamValue for Option<f32> {
    fn to_text(&self) -> String {
        self.map_or_else(|| "none".into(), |v| v.to_string())
    }
    const KIND: &'static str = "float|none";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim() {
            "none" | "off" => Ok(None),
            v => f64::parse_str(v).and_then(narrow),
        }
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::String(s) => Self::parse_str(s),
            other => f64::from_toml(other).and_then(narrow),
        }
    }
}

/// `x` as a finite f32: a finite f64 beyond f32's range (3.4e38) would become infinite.
fn narrow(x: f64) -> std::result::Result<Option<f32>, String> {
    let v = x as f32;
    if v.is_finite() {
        Ok(Some(v))
    } else {
        Err(format!(
            "expected a finite number within +-3.4e38 (a 32-bit float), found {x}"
        ))
    }
}

impl ParamValue for bool {
    fn to_text(&self) -> String {
        self.to_string()
    }
    const KIND: &'static str = "bool";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim() {
            "true" | "1" | "yes" => Ok(true),
            "false" | "0" | "no" => Ok(false),
            _ => Err(format!("expected true or false, found {s:?}")),
        }
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::Boolean(b) => Ok(*b),
            other => Err(format!("expected true or false, found {other}")),
        }
    }
}

/// A tracker's parameter set.
pub trait Params: Default + Clone {
    /// The tracker's name on the command line (`sort`, `bytetrack`).
    const TRACKER: &'static str;
    /// Every parameter, in declaration order.
    const DEFS: &'static [ParamDef];
    /// Sets one parameter from text (`--set key=value`). Unknown keys and bad values are errors.
    fn set(&mut self, key: &str, value: &str) -> Result<()>;
    /// Sets one parameter from a TOML value; `Err` holds the reason (the caller adds the file).
    fn set_toml(&mut self, key: &str, value: &toml::Value) -> std::result::Result<(), String>;
    /// The current value of a parameter as text.
    fn get(&self, key: &str) -> Option<String>;

    /// Applies a TOML file of `key = value` lines (optionally under a `[<tracker>]` table). Unknown keys are
    /// errors naming the key and the file.
    fn apply_toml_file(&mut self, path: &Path) -> Result<()> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        self.apply_toml_str(&text, path)
    }

    /// [`Params::apply_toml_file`] on text; `path` is only used in errors.
    fn apply_toml_str(&mut self, text: &str, path: &Path) -> Result<()> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            // The parser reports a byte range; errors elsewhere name the 1-based line.
            let location = match e.span() {
                Some(span) => {
                    let before = &text.as_bytes()[..span.start.min(text.len())];
                    Location::line(path, before.iter().filter(|&&b| b == b'\n').count() + 1)
                }
                None => Location::file(path),
            };
            Error::invalid(location, format!("not valid TOML: {}", e.message()))
        })?;
        self.apply_table(&table, path, None)
    }

    #[doc(hidden)]
    fn apply_table(
        &mut self,
        table: &toml::Table,
        path: &Path,
        section: Option<&str>,
    ) -> Result<()> {
        for (key, value) in table {
            if section.is_none() && key == Self::TRACKER {
                if let toml::Value::Table(t) = value {
                    self.apply_table(t, path, Some(key))?;
                    continue;
                }
            }
            let shown = match section {
                Some(s) => format!("{s}.{key}"),
                None => key.clone(),
            };
            if !Self::DEFS.iter().any(|d| d.name == key) {
                return Err(Error::invalid(
                    Location::file(path),
                    format!(
                        "unknown parameter `{shown}` for tracker {}; known: {}",
                        Self::TRACKER,
                        known_names(Self::DEFS)
                    ),
                ));
            }
            self.set_toml(key, value).map_err(|why| {
                Error::invalid(Location::file(path), format!("parameter `{shown}`: {why}"))
            })?;
        }
        Ok(())
    }
}

/// Comma-separated parameter names, for error messages.
pub fn known_names(defs: &[ParamDef]) -> String {
    defs.iter().map(|d| d.name).collect::<Vec<_>>().join(", ")
}

/// The `--list-params` table: name, type, default, current value (when it differs), documentation.
pub fn describe<P: Params>(current: &P) -> String {
    let mut s = format!("Parameters of tracker `{}`:\n", P::TRACKER);
    let width = P::DEFS.iter().map(|d| d.name.len()).max().unwrap_or(0);
    for d in P::DEFS {
        let cur = current.get(d.name).unwrap_or_default();
        let _ = write!(
            s,
            "  {:width$}  {:7}  default {}",
            d.name, d.kind, d.default
        );
        if cur != d.default && cur.parse::<f64>().ok() != d.default.parse::<f64>().ok() {
            let _ = write!(s, " (set: {cur})");
        }
        let _ = writeln!(s, "\n      {}", d.doc.trim());
    }
    s
}

/// Splits `key=value` (as given to `--set`).
pub fn split_assignment(s: &str) -> Result<(&str, &str)> {
    match s.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim(), v.trim())),
        _ => Err(Error::config(format!(
            "--set expects key=value (for example track_thresh=0.6), found {s:?}"
        ))),
    }
}

/// `v` when it lies in `lo..=hi`, else the reason (for a parameter whose value outside the range would
/// make its tracker silently useless: an IoU threshold above 1 matches nothing).
pub fn in_range<T: PartialOrd + std::fmt::Display>(
    v: T,
    lo: T,
    hi: T,
) -> std::result::Result<T, String> {
    if v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(format!("expected a value in {lo}..={hi}, found {v}"))
    }
}

/// A parameter's value from the default written in its declaration: the literal itself, or, for a
/// parameter whose values are names (BoT-SORT's `cmc`), the name as a string literal.
pub trait FromDefault<L>: Sized {
    /// The value of the declared default.
    fn from_default(literal: L) -> Self;
}

impl<T: ParamValue> FromDefault<T> for T {
    fn from_default(literal: T) -> T {
        literal
    }
}

/// A declared default as `--list-params` shows it: a string literal without its quotes.
pub const fn default_text(literal: &'static str) -> &'static str {
    let b = literal.as_bytes();
    if b.len() >= 2 && b[0] == b'"' && b[b.len() - 1] == b'"' {
        let (_, rest) = b.split_at(1);
        let (inner, _) = rest.split_at(rest.len() - 1);
        match std::str::from_utf8(inner) {
            Ok(s) => s,
            Err(_) => literal,
        }
    } else {
        literal
    }
}

/// Declares a params struct whose every field is defined once: doc, type, default and, where values
/// outside it make no sense, the accepted range (`in LO..=HI`). Generates the struct, `Default`, and
/// [`Params`].
macro_rules! tracker_params {
    (
        $(#[$meta:meta])*
        pub struct $name:ident for $tracker:literal {
            $( $(#[doc = $doc:literal])+ $field:ident : $ty:ty = $default:literal
                $(in $lo:literal ..= $hi:literal)?, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $crate::trackers::params::FromDefault::from_default($default), )* }
            }
        }

        impl Params for $name {
            const TRACKER: &'static str = $tracker;
            const DEFS: &'static [ParamDef] = &[
                $( ParamDef {
                    name: stringify!($field),
                    kind: <$ty as ParamValue>::KIND,
                    default: $crate::trackers::params::default_text(stringify!($default)),
                    doc: concat!($($doc),+),
                }, )*
            ];

            fn set(&mut self, key: &str, value: &str) -> Result<()> {
                match key {
                    $( stringify!($field) => {
                        let v = <$ty as ParamValue>::parse_str(value);
                        $( let v = v.and_then(|v| $crate::trackers::params::in_range(v, $lo, $hi)); )?
                        self.$field = v.map_err(|why| {
                            Error::config(format!("parameter `{}` of tracker {}: {}", key, $tracker, why))
                        })?;
                    } )*
                    _ => {
                        return Err(Error::config(format!(
                            "unknown parameter `{}` for tracker {}; known: {}",
                            key, $tracker, known_names(Self::DEFS)
                        )))
                    }
                }
                Ok(())
            }

            fn set_toml(&mut self, key: &str, value: &toml::Value) -> std::result::Result<(), String> {
                match key {
                    $( stringify!($field) => {
                        let v = <$ty as ParamValue>::from_toml(value);
                        $( let v = v.and_then(|v| $crate::trackers::params::in_range(v, $lo, $hi)); )?
                        self.$field = v?;
                    } )*
                    _ => return Err(format!("unknown parameter `{key}`")),
                }
                Ok(())
            }

            fn get(&self, key: &str) -> Option<String> {
                match key {
                    $( stringify!($field) => Some(self.$field.to_string()), )*
                    _ => None,
                }
            }
        }
    };
}

// Trackers defined in their own files declare their parameters with the same macro.
pub(crate) use tracker_params;

tracker_params! {
    /// SORT's parameters (Bewley et al. 2016; `abewley/sort` `Sort.__init__` defaults).
    pub struct SortParams for "sort" {
        /// Frames a track is kept without a matched detection before it is deleted.
        max_age: u32 = 1,
        /// Consecutive matched frames before a track is reported (tracks are also reported in the first
        /// min_hits frames of a run).
        min_hits: u32 = 3,
        /// Minimum IoU (continuous pixels) between a detection and a predicted track for a match.
        iou_threshold: f64 = 0.3 in 0.0..=1.0,
    }
}

tracker_params! {
    /// ByteTrack's parameters (Zhang et al. 2022), defaults of its demo script (`tools/demo_track.py`).
    /// Its MOT17 evaluation uses track_thresh 0.6, match_thresh 0.9, min_box_area 100.
    pub struct ByteTrackParams for "bytetrack" {
        /// Detections scoring above this enter the first association; those between 0.1 and this the
        /// second; new tracks need track_thresh + 0.1.
        track_thresh: f64 = 0.5 in 0.0..=1.0,
        /// Cost limit (1 - IoU, fused with the score unless mot20) of the first association.
        match_thresh: f64 = 0.8 in 0.0..=1.0,
        /// Frames a lost track is kept (at 30 fps; scaled by frame_rate / 30).
        track_buffer: u32 = 30,
        /// Frame rate of the video; the lost-track buffer is int(frame_rate / 30 * track_buffer) frames.
        frame_rate: f64 = 30.0 in 0.001..=1000000.0,
        /// Output filter: tracks with w * h <= min_box_area are not reported.
        min_box_area: f64 = 10.0,
        /// Output filter: tracks with w / h > aspect_ratio_thresh are not reported (MOT17 pedestrians).
        aspect_ratio_thresh: f64 = 1.6,
        /// MOT20 mode: no fusion of the IoU with the detection score.
        mot20: bool = false,
    }
}

tracker_params! {
    /// OC-SORT's parameters (Cao et al. 2023), the original `OCSort.__init__` defaults with `det_thresh` = the
    /// MOT17 evaluation's `track_thresh`.
    pub struct OcSortParams for "ocsort" {
        /// Detections scoring above this are associated and start tracks.
        det_thresh: f64 = 0.6 in 0.0..=1.0,
        /// Frames a track is kept without a matched detection before it is deleted.
        max_age: u32 = 30,
        /// Consecutive matched frames before a track is reported (also reported in the first min_hits frames).
        min_hits: u32 = 3,
        /// Minimum IoU for a match, in the first association and in the recovery (OCR) association.
        iou_threshold: f64 = 0.3 in 0.0..=1.0,
        /// Frames between the two observations that estimate a track's direction of motion (OCM).
        delta_t: u32 = 3 in 0..=1000,
        /// Weight of the direction-consistency cost (OCM) added to the IoU.
        inertia: f64 = 0.2 in 0.0..=100.0,
        /// Also match detections with 0.1 < score < det_thresh to unmatched tracks (BYTE), before OCR.
        use_byte: bool = false,
    }
}

tracker_params! {
    /// DeepSORT's parameters (Wojke et al. 2017), named as in nwojke/deep_sort's `deep_sort_app.py` and
    /// `Tracker`; defaults are the settings of its README's MOT16 example (`--min_confidence=0.3
    /// --nn_budget=100`, the rest `deep_sort_app.py`'s and `Tracker`'s defaults), the run
    /// `reference/trackers/vtest/deepsort_original` was made with.
    pub struct DeepSortParams for "deepsort" {
        /// Detections scoring below this are dropped before tracking (`confidence >= min_confidence` kept).
        min_confidence: f64 = 0.3,
        /// Detections lower than this many pixels are dropped (`create_detections`' min_height).
        min_detection_height: f64 = 0.0,
        /// Non-maximum suppression: a detection overlapping a higher-scoring one by more than this fraction
        /// of its own area (+1-pixel areas) is dropped; 1 keeps every detection.
        nms_max_overlap: f64 = 1.0 in 0.0..=1.0,
        /// Cosine distance limit of the appearance matching (NearestNeighborDistanceMetric's
        /// matching_threshold).
        max_cosine_distance: f64 = 0.2 in 0.0..=2.0,
        /// Appearance samples kept per track (the gallery); 0 keeps all.
        nn_budget: u32 = 100,
        /// 1 - IoU limit of the IoU matching of unconfirmed and just-missed tracks.
        max_iou_distance: f64 = 0.7 in 0.0..=1.0,
        /// Frames a confirmed track survives without a match (also the matching cascade's depth).
        max_age: u32 = 30,
        /// Consecutive matches before a track is confirmed (a tentative track that misses once is deleted).
        n_init: u32 = 3,
        /// Weight of the Mahalanobis distance in the appearance matching's cost, lambda d_maha + (1 -
        /// lambda) d_cos (DeepSORT paper eq. 5, thesis eq. 4.12); 0 is the original's cosine-only cost.
        lambda: f64 = 0.0 in 0.0..=1.0,
    }
}

tracker_params! {
    /// StrongSORT's parameters (Du et al. 2023), as dyhBUPT/StrongSORT's `opts.py` sets them for
    /// `strong_sort.py MOT17 val --NSA --EMA --MC --woC` (the run `reference/trackers/vtest/
    /// strongsort_original` was made with): DeepSORT's parameters and its four options.
    pub struct StrongSortParams for "strongsort" {
        /// Detections scoring below this are dropped before tracking.
        min_confidence: f64 = 0.6,
        /// Detections lower than this many pixels are dropped.
        min_detection_height: f64 = 0.0,
        /// Non-maximum suppression overlap limit (1 keeps every detection).
        nms_max_overlap: f64 = 1.0 in 0.0..=1.0,
        /// Cosine distance limit of the appearance matching: opts.py's 0.3 plus 0.05 with MC.
        max_cosine_distance: f64 = 0.35 in 0.0..=2.0,
        /// Appearance samples kept per track; 1 with EMA (the smoothed feature), 0 keeps all.
        nn_budget: u32 = 1,
        /// 1 - IoU limit of the IoU matching.
        max_iou_distance: f64 = 0.7 in 0.0..=1.0,
        /// Frames a confirmed track survives without a match.
        max_age: u32 = 30,
        /// Consecutive matches before a track is confirmed.
        n_init: u32 = 3,
        /// EMA: a track's feature is the moving average of its matches' features (else DeepSORT's gallery).
        ema: bool = true,
        /// EMA's weight of the old feature (opts.py's EMA_alpha).
        ema_alpha: f64 = 0.9 in 0.0..=1.0,
        /// NSA: the Kalman update's measurement noise is scaled by 1 - the detection's confidence.
        nsa: bool = true,
        /// MC: the appearance cost is mc_lambda * cosine + (1 - mc_lambda) * Mahalanobis distance.
        mc: bool = true,
        /// MC's weight of the cosine distance (opts.py's MC_lambda).
        mc_lambda: f64 = 0.98 in 0.0..=1.0,
        /// woC: one appearance matching of all confirmed tracks instead of DeepSORT's cascade.
        woc: bool = true,
        /// Solve with SciPy's linear_sum_assignment instead of scikit-learn 0.19.2's Hungarian solver
        /// (StrongSORT's; they break ties differently, which changes ids).
        scipy_assignment: bool = false,
    }
}

#[cfg(test)]
mod tests {

    /// Found by the lookback_params fuzz target: a finite f64 beyond f32's range was taken and became
    /// infinite (and `--list-params` then printed a value that `--set` refuses).
    #[test]
    fn an_f32_parameter_refuses_values_beyond_f32() {
        let e = <Option<f32>>::parse_str("5.5e64").unwrap_err();
        assert_eq!(
            e,
            "expected a finite number within +-3.4e38 (a 32-bit float), found 55000000000000000000000000000000000000000000000000000000000000000"
        );
        assert_eq!(<Option<f32>>::parse_str("2.5"), Ok(Some(2.5)));
        assert_eq!(<Option<f32>>::parse_str("none"), Ok(None));
    }

    use super::*;

    #[test]
    fn defaults_are_the_references() {
        let s = SortParams::default();
        assert_eq!((s.max_age, s.min_hits, s.iou_threshold), (1, 3, 0.3));
        let b = ByteTrackParams::default();
        assert_eq!(
            (
                b.track_thresh,
                b.match_thresh,
                b.track_buffer,
                b.min_box_area,
                b.mot20
            ),
            (0.5, 0.8, 30, 10.0, false)
        );
        assert_eq!(SortParams::DEFS.len(), 3);
        assert_eq!(ByteTrackParams::DEFS[6].name, "mot20");
        assert_eq!(ByteTrackParams::DEFS[6].kind, "bool");
        assert!(ByteTrackParams::DEFS[0].doc.contains("first association"));
    }

    #[test]
    fn values_outside_their_range_are_refused_and_leave_the_old_value() {
        let mut s = SortParams::default();
        let e = s.set("iou_threshold", "2").unwrap_err().to_string();
        assert!(e.contains("expected a value in 0..=1, found 2"), "{e}");
        assert_eq!(s.iou_threshold, 0.3);
        let mut b = ByteTrackParams::default();
        assert!(b.set("frame_rate", "0").is_err());
        assert!(b.set("frame_rate", "-30").is_err());
        assert!(b.set("track_thresh", "-3").is_err());
        b.set("frame_rate", "14").unwrap();
        assert_eq!(b.frame_rate, 14.0);
        let table: toml::Table = "match_thresh = 1.5".parse().unwrap();
        assert!(b.apply_table(&table, Path::new("c.toml"), None).is_err());
        let mut o = crate::trackers::OcSortParams::default();
        assert!(o.set("inertia", "1e308").is_err());
        assert!(o.set("det_thresh", "1.1").is_err());
        o.set("delta_t", "0").unwrap();
    }

    #[test]
    fn toml_syntax_errors_name_the_line() {
        let mut b = ByteTrackParams::default();
        let text = "track_thresh = 0.6\nmatch_thresh = 0.9\ntrack_thresh = 0.7\n";
        let e = b
            .apply_toml_str(text, Path::new("c.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("c.toml:3: not valid TOML"), "{e}");
    }

    #[test]
    fn set_and_errors() {
        let mut b = ByteTrackParams::default();
        b.set("mot20", "true").unwrap();
        b.set("track_buffer", "14").unwrap();
        assert!(b.mot20);
        assert_eq!(b.track_buffer, 14);
        let e = b.set("track_buffer", "-1").unwrap_err().to_string();
        assert!(
            e.contains("track_buffer") && e.contains("non-negative integer"),
            "{e}"
        );
        let e = b.set("nope", "1").unwrap_err().to_string();
        assert!(e.contains("unknown parameter `nope`"), "{e}");
        assert_eq!(split_assignment("a=1").unwrap(), ("a", "1"));
        assert!(split_assignment("a").is_err());
    }

    #[test]
    fn toml_config() {
        let mut b = ByteTrackParams::default();
        let p = Path::new("cfg.toml");
        b.apply_toml_str(
            "track_thresh = 0.6\nmatch_thresh = 0.9\nmin_box_area = 100\n",
            p,
        )
        .unwrap();
        assert_eq!(
            (b.track_thresh, b.match_thresh, b.min_box_area),
            (0.6, 0.9, 100.0)
        );
        b.apply_toml_str("[bytetrack]\ntrack_buffer = 25\n", p)
            .unwrap();
        assert_eq!(b.track_buffer, 25);
        let e = b
            .apply_toml_str("max_age = 3\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cfg.toml") && e.contains("`max_age`"), "{e}");
        let e = b.apply_toml_str("mot20 = 1\n", p).unwrap_err().to_string();
        assert!(e.contains("`mot20`") && e.contains("true or false"), "{e}");
        let mut s = SortParams::default();
        let e = s
            .apply_toml_str("[sort]\nmax_agee = 3\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`sort.max_agee`"), "{e}");
        assert!(describe(&s).contains("iou_threshold"));
    }
}
