//! KITTI detections for the sequences of a seqmap: one folder per class in AB3DMOT's layout
//! (`pointrcnn_Car_val/0001.txt`, the 15-column rows of [`read_kitti_detections`]), read for every sequence
//! of a KITTI seqmap, checked against it, and grouped by frame for a tracker.
//!
//! Beyond the row format, a tracker input must hold what a KITTI run can use: type codes 1 (Pedestrian),
//! 2 (Car) or 3 (Cyclist), and frames inside the sequence (`0..n`, n = the seqmap's last column, which
//! KITTI's evaluation reads as the number of frames). Anything else is an error naming the file and line.
//!
//! ```
//! use kestrel::io::kitti_dets::parse_sequence_detections;
//! use std::path::Path;
//! let text = "0,2,298.3,165.2,458.2,293.4,8.3,1.96,1.81,4.75,-4.57,1.84,13.53,-2.11,-1.79\n";
//! let dets = parse_sequence_detections(text, Path::new("0001.txt"), "0001", 447, Path::new("seqmap")).unwrap();
//! assert_eq!((dets[0].frame, dets[0].class_name()), (0, Some("Car")));
//! let e = parse_sequence_detections(text, Path::new("0001.txt"), "0001", 0, Path::new("seqmap"));
//! assert!(e.unwrap_err().to_string().starts_with("0001.txt:1: field `frame`"));
//! ```

use crate::error::{Error, Location, Result};
use crate::io::kitti::{KittiDetection, KittiSeqmapEntry, parse_kitti_detections};
use crate::io::text::{LineCtx, MAX_FIELDS, is_blank, numbered_lines, read_text, split_fields};
use crate::types::Detection;
use std::path::{Path, PathBuf};

/// The KITTI type name of an AB3DMOT type code: 1 Pedestrian, 2 Car, 3 Cyclist.
pub fn type_name(code: i32) -> Option<&'static str> {
    match code {
        1 => Some("Pedestrian"),
        2 => Some("Car"),
        3 => Some("Cyclist"),
        _ => None,
    }
}

/// One sequence's detections, grouped by frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceDetections {
    /// Sequence name (`0001`).
    pub name: String,
    /// Frames in the sequence (the seqmap's last column): frames are `0..n_frames`.
    pub n_frames: u32,
    /// `frames[f]` = the detections of 0-based frame `f`, in file order (folders in the order given), up
    /// to the last frame holding one ([`SequenceDetections::get`] answers for every frame).
    pub frames: Vec<Vec<Detection>>,
}

impl SequenceDetections {
    /// The detections of frame `f` (empty for frames without any).
    pub fn get(&self, f: u32) -> &[Detection] {
        self.frames.get(f as usize).map_or(&[], Vec::as_slice)
    }

    /// The type codes present, increasing.
    pub fn classes(&self) -> Vec<i32> {
        let mut c: Vec<i32> = self.frames.iter().flatten().map(|d| d.class).collect();
        c.sort_unstable();
        c.dedup();
        c
    }
}

/// The field `index` (0-based) of the `row`-th non-blank line, with its line number: the detection
/// parser turns every non-blank line into one row, in order, so a row's index finds its line again.
fn row_line(text: &str, row: usize, index: usize) -> (usize, String) {
    let (line_no, line) = numbered_lines(text)
        .filter(|(_, l)| !is_blank(l))
        .nth(row)
        .expect("one detection per non-blank line");
    let mut f = [""; MAX_FIELDS];
    split_fields(line, &mut f);
    (line_no, f[index].to_string())
}

/// Parses one sequence's detection file (see [`read_kitti_detections`]) and checks its rows against the
/// sequence: known type codes, frames below `n_frames`. `seqmap` names the seqmap in errors.
///
/// [`read_kitti_detections`]: crate::io::kitti::read_kitti_detections
pub fn parse_sequence_detections(
    text: &str,
    path: &Path,
    seq: &str,
    n_frames: u32,
    seqmap: &Path,
) -> Result<Vec<KittiDetection>> {
    let dets = parse_kitti_detections(text, path)?;
    for (k, d) in dets.iter().enumerate() {
        if type_name(d.class).is_none() {
            let (line, found) = row_line(text, k, 1);
            return Err(LineCtx { path, line }.err(
                "type",
                "a type code 1 (Pedestrian), 2 (Car) or 3 (Cyclist)",
                &found,
            ));
        }
        if d.frame >= n_frames {
            let (line, found) = row_line(text, k, 0);
            let expected = format!(
                "a frame of sequence {seq}: 0..{} ({n_frames} frames in {})",
                n_frames.saturating_sub(1),
                seqmap.display()
            );
            return Err(LineCtx { path, line }.err("frame", &expected, &found));
        }
    }
    Ok(dets)
}

/// Reads one sequence's detection file, checked as [`parse_sequence_detections`] checks it.
pub fn read_sequence_detections(
    path: &Path,
    seq: &str,
    n_frames: u32,
    seqmap: &Path,
) -> Result<Vec<KittiDetection>> {
    let text = read_text(path)?;
    parse_sequence_detections(&text, path, seq, n_frames, seqmap)
}

/// Reads the detections of every sequence of `seqmap` from each folder of `dirs` (`<dir>/<seq>.txt`,
/// which must exist), checked as [`parse_sequence_detections`] checks them, grouped by frame.
pub fn read_seqmap_detections(
    dirs: &[PathBuf],
    seqmap: &[KittiSeqmapEntry],
    seqmap_path: &Path,
) -> Result<Vec<SequenceDetections>> {
    let mut out = Vec::with_capacity(seqmap.len());
    for e in seqmap {
        let mut frames: Vec<Vec<Detection>> = Vec::new();
        for dir in dirs {
            let path = dir.join(format!("{}.txt", e.name));
            if !path.is_file() {
                return Err(Error::invalid(
                    Location::file(&path),
                    format!(
                        "no detection file for sequence {} of {} (every folder needs one per sequence)",
                        e.name,
                        seqmap_path.display()
                    ),
                ));
            }
            for d in read_sequence_detections(&path, &e.name, e.last_frame, seqmap_path)? {
                let f = d.frame as usize;
                if frames.len() <= f {
                    frames.resize(f + 1, Vec::new());
                }
                frames[f].push(d.to_detection());
            }
        }
        out.push(SequenceDetections {
            name: e.name.clone(),
            n_frames: e.last_frame,
            frames,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROW: &str = "1.9605,1.8137,4.7549,-4.5720,1.8435,13.5308,-2.1125,-1.7867";

    #[test]
    fn unknown_types_and_frames_name_the_line() {
        let p = Path::new("d.txt");
        let m = Path::new("map");
        let text = format!("0,2,1,1,5,5,0.5,{ROW}\n\n1,4,1,1,5,5,0.5,{ROW}\n");
        let e = parse_sequence_detections(&text, p, "0007", 10, m)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "d.txt:3: field `type`: expected a type code 1 (Pedestrian), 2 (Car) or 3 (Cyclist), found \"4\""
        );
        let text = format!("0,2,1,1,5,5,0.5,{ROW}\n 10,1,1,1,5,5,0.5,{ROW}\n");
        let e = parse_sequence_detections(&text, p, "0007", 10, m)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "d.txt:2: field `frame`: expected a frame of sequence 0007: 0..9 (10 frames in map), found \"10\""
        );
        assert_eq!(
            parse_sequence_detections(&text, p, "0007", 11, m)
                .unwrap()
                .len(),
            2
        );
    }

    #[test]
    fn grouped_by_frame_with_empty_frames() {
        let dir = std::env::temp_dir().join(format!("kestrel_kitti_dets_{}", std::process::id()));
        let (a, b) = (dir.join("a"), dir.join("b"));
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        std::fs::write(a.join("0003.txt"), format!("2,2,1,1,5,5,0.5,{ROW}\n")).unwrap();
        std::fs::write(
            b.join("0003.txt"),
            format!("2,1,2,2,6,6,0.7,{ROW}\n0,1,2,2,6,6,0.7,{ROW}\n"),
        )
        .unwrap();
        let map = [KittiSeqmapEntry {
            name: "0003".into(),
            first_frame: 0,
            last_frame: 4,
        }];
        let s = read_seqmap_detections(&[a.clone(), b.clone()], &map, Path::new("m")).unwrap();
        assert_eq!(s[0].n_frames, 4);
        let per_frame: Vec<Vec<i32>> = (0..5)
            .map(|f| s[0].get(f).iter().map(|d| d.class).collect())
            .collect();
        assert_eq!(per_frame, vec![vec![1], vec![], vec![2, 1], vec![], vec![]]);
        assert_eq!(s[0].classes(), vec![1, 2]);
        std::fs::remove_file(b.join("0003.txt")).unwrap();
        let e = read_seqmap_detections(&[a, b.clone()], &map, Path::new("m"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&b.join("0003.txt").display().to_string()),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
