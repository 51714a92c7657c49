//! The corpus of malformed files in `tests/fixtures/malformed/`: each gives its documented error
//! (docs/formats.md, "Errors"), naming file, line, field and what was expected — never a panic.

use crate::common;

use kestrel::detect::classes::ClassNames;
use kestrel::flow::sequence::read_points_csv;
use kestrel::io::frames;
use kestrel::io::jsonl::read_jsonl;
use kestrel::io::kitti::{read_kitti, read_kitti_detections, read_kitti_seqmap};
use kestrel::io::layout::read_seqmap;
use kestrel::io::mot::{DetOptions, read_detections, read_results, read_rows, write_results};
use kestrel::io::otb::read_otb;
use kestrel::io::seqinfo::SeqInfo;
use kestrel::trackers::{ByteTrackParams, Params};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    common::repo_dir()
        .join("tests/fixtures/malformed")
        .join(name)
}

/// Runs `read` on the fixture and checks the whole message: `<path><rest>`.
fn check<T: std::fmt::Debug>(
    name: &str,
    read: impl Fn(&std::path::Path) -> kestrel::Result<T>,
    rest: &str,
) {
    let path = fixture(name);
    let err = read(&path).expect_err(name);
    assert_eq!(
        err.to_string(),
        format!("{}{rest}", path.display()),
        "{name}"
    );
}

fn dets(p: &std::path::Path) -> kestrel::Result<usize> {
    read_detections(p, &DetOptions::default()).map(|d| d.len())
}

#[test]
fn mot_rows() {
    check(
        "mot_wrong_column_count.txt",
        read_rows,
        ":2: expected 6 to 10 fields (frame, id, bb_left, bb_top, bb_width, bb_height[, conf, class, \
         visibility] or [, conf, x, y, z]), found 5",
    );
    check(
        "mot_non_numeric.txt",
        read_rows,
        ":2: field `bb_top`: expected a finite number, found \"twenty\"",
    );
    check(
        "mot_empty_field.txt",
        read_rows,
        ":2: field `bb_left`: expected a finite number, found \"\"",
    );
    check(
        "mot_binary.txt",
        read_rows,
        ":2: not UTF-8 text (is this a binary file?)",
    );
}

#[test]
fn detections_nan_negative_zero() {
    check(
        "det_nan.txt",
        dets,
        ":2: field `bb_width`: expected a finite number, found \"NaN\"",
    );
    check(
        "det_negative_width.txt",
        dets,
        ":3: field `bb_width`: expected a width > 0, found \"-5.5\"",
    );
    check(
        "det_zero_height.txt",
        dets,
        ":1: field `bb_height`: expected a height > 0, found \"0\"",
    );
    check(
        "det_infinite_score.txt",
        dets,
        ":1: field `conf`: expected a finite number, found \"inf\"",
    );
    // A coordinate this far out would swallow the box's width in rounding: named as it is in the file.
    check(
        "det_huge_left.txt",
        dets,
        ":2: field `bb_left`: expected a coordinate within ±10000000 pixels, found \"1e200\"",
    );
    // Frames further apart than `io::MAX_FRAMES` are one error for the file (found by fuzzing, which
    // also found that frames far apart but within it held an index entry per frame between them).
    check(
        "det_frame_span_huge.txt",
        dets,
        ": frames span 1..60000002: more than 50000000 frames in one sequence",
    );
    // With skip_invalid the same files load, and the dropped rows are counted for the warning.
    let skip = DetOptions {
        skip_invalid: true,
        min_score: None,
    };
    for (name, kept, skipped) in [
        ("det_nan.txt", 1, 1),
        ("det_negative_width.txt", 2, 1),
        ("det_zero_height.txt", 0, 1),
        ("det_infinite_score.txt", 0, 1),
    ] {
        let d = read_detections(&fixture(name), &skip).unwrap();
        assert_eq!((d.len(), d.skipped()), (kept, skipped), "{name}");
    }
}

#[test]
fn results() {
    check(
        "results_frame_zero.txt",
        read_results,
        ":2: field `frame`: expected a 1-based frame number (an integer >= 1), found \"0\"",
    );
    check(
        "results_duplicate_id.txt",
        read_results,
        ":4: id 2 appears twice in frame 1 (first on line 2); ids must be unique within a frame",
    );
    check(
        "results_fractional_id.txt",
        read_results,
        ":2: field `id`: expected an integer, found \"1.5\"",
    );
    // The raw reader accepts repeated ids (ground truth readers check them with context), but the result
    // writer refuses them and leaves no file behind.
    let rows = read_rows(&fixture("results_duplicate_id.txt")).unwrap();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("io_malformed_results");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out.txt");
    let e = write_results(&out, &rows).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: frame 1 has id 2 more than once; ids must be unique within a frame (TrackEval rejects such files)",
            out.display()
        )
    );
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "no output and no temporary file"
    );
}

#[test]
fn seqinfo() {
    check(
        "seqinfo_bad_value.ini",
        SeqInfo::read,
        ":5: field `seqLength`: expected an integer, found \"six hundred\"",
    );
    // A length that would size per-frame tables of tens of gigabytes is refused, not allocated.
    check(
        "seqinfo_huge_length.ini",
        SeqInfo::read,
        ":5: field `seqLength`: expected a number of frames 1..=50000000, found \"4000000000\"",
    );
    check(
        "seqinfo_missing_key.ini",
        SeqInfo::read,
        ": [Sequence] is missing the key `imHeight`",
    );
    check(
        "seqinfo_misspelt_key.ini",
        SeqInfo::read,
        ": [Sequence] is missing the key `seqLength` (unknown keys present: seqLenght)",
    );
    check(
        "seqinfo_no_section.ini",
        SeqInfo::read,
        ":1: `key=value` before any section header; expected [Sequence] first",
    );
    check(
        "seqinfo_duplicate_key.ini",
        SeqInfo::read,
        ":6: key `seqLength` given twice",
    );
    check(
        "seqmap_no_header.txt",
        read_seqmap,
        ":1: field `header`: expected the header line `name` (TrackEval skips the first line), found \"MOT17-02-FRCNN\"",
    );
}

#[test]
fn kitti() {
    check(
        "kitti_wrong_column_count.txt",
        read_kitti,
        ":2: expected 17 fields (frame track_id type truncated occluded alpha bbox_left bbox_top \
         bbox_right bbox_bottom height width length x y z rotation_y) or 18 with score, found 16",
    );
    // Found by the kitti_labels fuzz target: a comma-separated row with an empty type field.
    check(
        "kitti_empty_type.txt",
        read_kitti,
        ":1: field `type`: expected an object type name (Car, Pedestrian, DontCare, ...), found \"\"",
    );
    check(
        "kitti_bad_occluded.txt",
        read_kitti,
        ":1: field `occluded`: expected an occlusion state -1, 0, 1, 2 or 3, found \"5\"",
    );
    check(
        "kitti_seqmap_huge.txt",
        read_kitti_seqmap,
        ":2: field `last_frame`: expected a frame number >= first_frame and below 50000000, found \"4000000000\"",
    );
    check(
        "kitti_detection_wrong_column_count.txt",
        read_kitti_detections,
        ":1: expected 15 fields (frame, type, x1, y1, x2, y2, score, h, w, l, x, y, z, rot_y, alpha), found 14",
    );
}

#[test]
fn otb_and_jsonl() {
    check(
        "otb_three_fields.txt",
        read_otb,
        ":2: expected 4 fields (x, y, w, h) separated by commas, tabs or spaces, found 3",
    );
    check(
        "otb_blank_line_inside.txt",
        read_otb,
        ":2: blank line between boxes; every line of an OTB file is one frame",
    );
    check(
        "jsonl_bad_track.jsonl",
        read_jsonl,
        ":2: expected a frame record {\"frame\": N, \"tracks\": [...]}: missing field `bbox` at line 1 column 29",
    );
}

fn bytetrack_config(p: &Path) -> kestrel::Result<ByteTrackParams> {
    let mut b = ByteTrackParams::default();
    b.apply_toml_file(p)?;
    Ok(b)
}

#[test]
fn tracker_config_toml() {
    // A key or value of the table has no position once parsed: these name the file and the key.
    check(
        "toml_unknown_key.toml",
        bytetrack_config,
        ": unknown parameter `track_treshold` for tracker bytetrack; known: track_thresh, match_thresh, \
         track_buffer, frame_rate, min_box_area, aspect_ratio_thresh, mot20",
    );
    check(
        "toml_out_of_range.toml",
        bytetrack_config,
        ": parameter `bytetrack.match_thresh`: expected a value in 0..=1, found 1.5",
    );
    // A table header of empty keys (found by fuzzing: the parser's error path holds 70 KB, which the
    // fuzz target's allocation bound for TOML allows).
    check(
        "toml_empty_keys.toml",
        bytetrack_config,
        ":1: not valid TOML: unquoted keys cannot be empty, expected letters, numbers, `-`, `_`",
    );
    // A syntax error has a position: its line.
    check(
        "toml_syntax.toml",
        bytetrack_config,
        ":2: not valid TOML: extra `=`, expected nothing",
    );
}

#[test]
fn points_and_class_names() {
    check(
        "points_bad_y.csv",
        read_points_csv,
        ":3: field `y`: expected a finite number, found \"abc\"",
    );
    check(
        "points_none.csv",
        read_points_csv,
        ": no points: expected lines `x,y`",
    );
    check(
        "names_empty.txt",
        ClassNames::read,
        ": the class names file has no names (expected one class name per line)",
    );
}

/// Frames whose header promises more than the file holds, or that are broken in ways found by fuzzing:
/// refused before anything is allocated for the promised size. `load_rgb` is the one frame loader:
/// baseline JPEGs through the libjpeg-exact `io::jpeg`, the rest through the `image` crate.
#[test]
fn images() {
    let rgb = |p: &Path| frames::load_rgb(p).map(|i| i.dimensions());
    check(
        "png_huge_dimensions.png",
        rgb,
        ": the header declares a 60000x60000 image, more pixels than the file's 74 bytes can hold \
         (was it cut short?)",
    );
    check(
        "jpeg_huge_frame.jpg",
        rgb,
        ": corrupt JPEG: a 65000x65000 frame cannot be coded in the file's 686 bytes (was it cut short?)",
    );
    // libjpeg refuses a second frame header too (JERR_SOF_DUPLICATE); the decoder read it as three more
    // components and indexed past its planes.
    check(
        "jpeg_two_frame_headers.jpg",
        rgb,
        ": corrupt JPEG: two frame headers (SOF markers)",
    );
    // Found by fuzzing: luma 2x2 beside a 3x2 chroma, a 3/2 upsampling the exact decoder read past a
    // row for. It now leaves such files to the `image` crate (libjpeg refuses them too).
    let bytes = std::fs::read(fixture("jpeg_fractional_sampling.jpg")).unwrap();
    assert!(matches!(kestrel::io::jpeg::decode_rgb(&bytes), Ok(None)));
    // The decoder ran out of bytes (it used to say only "failed to fill whole buffer").
    check(
        "bmp_cut_short.bmp",
        rgb,
        ": truncated image: the file ends before its pixels do (was it cut short?)",
    );
}

#[test]
fn missing_file_names_the_path() {
    let p = fixture("does_not_exist.txt");
    let e = read_rows(&p).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: ", p.display())), "{e}");
}

/// DeepSORT's `.npy` detection files (`io::npy`): the file is named, the row given 0-based as `arr[row]`
/// indexes it.
#[test]
fn npy_detections() {
    use kestrel::io::npy::{NpyOptions, read_npy_detections};
    let any =
        |p: &std::path::Path| read_npy_detections(p, &NpyOptions::default()).map(|d| d.dets.len());
    check(
        "npy_text.npy",
        any,
        ": not a NumPy .npy file (it does not start with the \\x93NUMPY magic); expected DeepSORT's \
         detections saved by np.save",
    );
    check(
        "npy_wrong_dtype.npy",
        any,
        ": dtype '<i8': expected float32 ('<f4') or float64 ('<f8') values",
    );
    check(
        "npy_one_dimensional.npy",
        any,
        ": shape (12,): expected a 2-D array, one row per detection (10 MOTChallenge detection columns, \
         then the feature)",
    );
    check(
        "npy_no_features.npy",
        any,
        ": shape (2, 10): expected more than 10 columns (10 MOTChallenge detection columns, then a \
         feature of at least one value)",
    );
    check(
        "npy_nan_feature.npy",
        any,
        ": row 1 (0-based, frame 1): feature value 2 (column 12) is NaN; expected finite numbers",
    );
    check(
        "npy_frame_zero.npy",
        any,
        ": row 1 (0-based): column `frame`: expected a 1-based frame number (an integer from 1 to \
         50000000), found 0",
    );
    check(
        "npy_negative_width.npy",
        any,
        ": row 2 (0-based, frame 2): column `bb_width`: expected a width > 0, found -5",
    );
    // Found by the npy fuzz target: a 37-byte file whose header claims 3.2 MB (the reader allocated it).
    check(
        "npy_header_longer_than_file.npy",
        any,
        ": the header declares 3211265 bytes but the file holds 25 after its 12-byte preamble (a \
         truncated or damaged file)",
    );
    // Found by the npy fuzz target: 40 nested `[` made npyz's header parser run for minutes.
    check(
        "npy_nested_header.npy",
        any,
        ": the header nests brackets deeper than {'shape': (...)}: expected a plain float32 or float64 \
         array's header as np.save writes it",
    );
    check(
        "npy_truncated.npy",
        any,
        ": holds 108 bytes of data, expected 2 x 14 values of 4 bytes for shape (2, 14) (a truncated \
         or damaged file)",
    );
    // A file whose features come from another model than the one given.
    check(
        "npy_width_4.npy",
        |p| {
            read_npy_detections(
                p,
                &NpyOptions {
                    feature_dim: Some(512),
                },
            )
            .map(|d| d.dets.len())
        },
        ": feature width 4 (shape (2, 14)) does not match the re-identification model's 512",
    );
    assert_eq!(any(&fixture("npy_width_4.npy")).unwrap(), 2);
}
