//! File formats: MOTChallenge, KITTI tracking, OTB, JSON Lines, and atomic output files.
//!
//! | module | files |
//! |---|---|
//! | [`mot`] | MOTChallenge `det.txt`, `gt.txt` and tracker results (6 to 10 columns, 1-based frames) |
//! | [`npy`] | DeepSORT's detection files: `.npy`, the 10 detection columns then the appearance feature |
//! | [`seqinfo`] | MOTChallenge `seqinfo.ini` |
//! | [`layout`] | a MOTChallenge split folder `<root>/<SEQ>/{det,gt,img1,seqinfo.ini}` and TrackEval seqmaps |
//! | [`frames`] | folders of images: listing them, and the one frame loader every path reads frames with |
//! | [`jpeg`] | a baseline JPEG decoder that reproduces libjpeg-turbo (OpenCV, Pillow) bit for bit |
//! | [`kitti`] | KITTI tracking labels / results (17 or 18 columns, 0-based frames), PointRCNN detections, seqmaps |
//! | [`kitti_dets`] | KITTI detection folders read for a seqmap (type codes and frames checked), grouped by frame |
//! | [`otb`] | OTB `groundtruth_rect.txt` |
//! | [`jsonl`] | one JSON object per frame, streamed |
//! | [`atomic`] | every output file: written to a temporary file beside it, renamed on success |
//!
//! Readers never panic and never drop a row silently: a malformed row is an [`Error`](crate::Error)
//! naming the file, the 1-based line, the column and what was expected. The formats, their conventions
//! and their errors are described in `docs/formats.md`.

pub mod atomic;
pub mod frames;
pub mod jpeg;
pub mod jsonl;
pub mod kitti;
pub mod kitti_dets;
pub mod layout;
pub mod mot;
pub mod npy;
pub mod otb;
pub mod seqinfo;
mod text;

pub use atomic::write_atomic;

/// The most frames one sequence may have (a `seqLength`, a KITTI seqmap's last frame, the frame span of a
/// MOTChallenge file). Larger values are refused with an error rather than allocating per-frame tables
/// for them: at 60 fps this is over nine days of video.
pub const MAX_FRAMES: u32 = 50_000_000;
