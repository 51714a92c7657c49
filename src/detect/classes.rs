//! Class names and the class filter (`--classes person,car` or `--classes 0,2`).
//!
//! ```
//! use kestrel::detect::classes::ClassNames;
//! let names = ClassNames::coco80();
//! assert_eq!(names.parse_filter("person,2").unwrap(), vec![0, 2]);
//! ```

use std::path::Path;

use crate::error::Location;
use crate::{Error, Result};

/// The 80 COCO class names in the order the YOLO family uses (the `coco80_classes.txt` list).
pub const COCO80: [&str; 80] = [
    "person",
    "bicycle",
    "car",
    "motorcycle",
    "airplane",
    "bus",
    "train",
    "truck",
    "boat",
    "traffic light",
    "fire hydrant",
    "stop sign",
    "parking meter",
    "bench",
    "bird",
    "cat",
    "dog",
    "horse",
    "sheep",
    "cow",
    "elephant",
    "bear",
    "zebra",
    "giraffe",
    "backpack",
    "umbrella",
    "handbag",
    "tie",
    "suitcase",
    "frisbee",
    "skis",
    "snowboard",
    "sports ball",
    "kite",
    "baseball bat",
    "baseball glove",
    "skateboard",
    "surfboard",
    "tennis racket",
    "bottle",
    "wine glass",
    "cup",
    "fork",
    "knife",
    "spoon",
    "bowl",
    "banana",
    "apple",
    "sandwich",
    "orange",
    "broccoli",
    "carrot",
    "hot dog",
    "pizza",
    "donut",
    "cake",
    "chair",
    "couch",
    "potted plant",
    "bed",
    "dining table",
    "toilet",
    "tv",
    "laptop",
    "mouse",
    "remote",
    "keyboard",
    "cell phone",
    "microwave",
    "oven",
    "toaster",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "scissors",
    "teddy bear",
    "hair drier",
    "toothbrush",
];

/// An ordered list of class names (index = the model's class index).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClassNames {
    names: Vec<String>,
}

impl ClassNames {
    /// The built-in COCO-80 list.
    pub fn coco80() -> Self {
        ClassNames {
            names: COCO80.iter().map(|s| s.to_string()).collect(),
        }
    }

    /// Names from text, one per line (blank lines and surrounding spaces ignored; a name may contain spaces).
    pub fn parse(text: &str, path_for_errors: &Path) -> Result<Self> {
        let names: Vec<String> = text
            .lines()
            .map(|l| l.trim().to_string())
            .filter(|l| !l.is_empty())
            .collect();
        if names.is_empty() {
            return Err(Error::invalid(
                Location::file(path_for_errors),
                "the class names file has no names (expected one class name per line)",
            ));
        }
        Ok(ClassNames { names })
    }

    /// Reads a names file (one name per line, e.g. `coco80_classes.txt`).
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// The names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of classes.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether there are no names.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The name of class `index`, if any.
    pub fn name(&self, index: usize) -> Option<&str> {
        self.names.get(index).map(String::as_str)
    }

    /// Parses a comma-separated filter of names (case-insensitive) or indices into sorted, unique indices.
    pub fn parse_filter(&self, spec: &str) -> Result<Vec<usize>> {
        let mut out = Vec::new();
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let idx = if let Ok(i) = item.parse::<usize>() {
                if i >= self.names.len() {
                    return Err(Error::config(format!(
                        "--classes: class index {i} is out of range (the names list has {} classes)",
                        self.names.len()
                    )));
                }
                i
            } else {
                self.names
                    .iter()
                    .position(|n| n.eq_ignore_ascii_case(item))
                    .ok_or_else(|| {
                        Error::config(format!(
                            "--classes: unknown class name `{item}` (expected a name from the names list, \
                             e.g. `{}`, or a 0-based index)",
                            self.names[0]
                        ))
                    })?
            };
            out.push(idx);
        }
        if out.is_empty() {
            return Err(Error::config(
                "--classes is empty: give class names or indices, e.g. `person,car`",
            ));
        }
        out.sort_unstable();
        out.dedup();
        Ok(out)
    }
}

/// A mask of length `num_classes` with `true` at the given indices.
pub fn class_mask(indices: &[usize], num_classes: usize) -> Vec<bool> {
    let mut m = vec![false; num_classes];
    for &i in indices {
        if i < num_classes {
            m[i] = true;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_by_name_and_index() {
        let n = ClassNames::coco80();
        assert_eq!(n.parse_filter("Car, person").unwrap(), vec![0, 2]);
        assert_eq!(n.parse_filter("traffic light").unwrap(), vec![9]);
        assert_eq!(n.parse_filter("79,0,0").unwrap(), vec![0, 79]);
        assert!(
            n.parse_filter("80")
                .unwrap_err()
                .to_string()
                .contains("out of range")
        );
        assert!(
            n.parse_filter("pedestrian")
                .unwrap_err()
                .to_string()
                .contains("pedestrian")
        );
        assert!(n.parse_filter(" , ").is_err());
    }

    #[test]
    fn names_file() {
        let n = ClassNames::parse("a\n\n b c \nd\n", Path::new("x.txt")).unwrap();
        assert_eq!(n.names(), &["a", "b c", "d"]);
        assert_eq!(n.parse_filter("B C").unwrap(), vec![1]);
        let e = ClassNames::parse("\n", Path::new("x.txt")).unwrap_err();
        assert!(e.to_string().starts_with("x.txt"));
        assert_eq!(class_mask(&[1, 5], 3), vec![false, true, false]);
    }
}
