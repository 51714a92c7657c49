//! Ground truth: the objects' boxes in the image, clipped to it, and how much of each is seen (exact areas
//! of rectangles, no pixel counting).

use super::Scene;
use crate::error::{Error, Result};
use crate::geometry::BBox;
use crate::io::mot::MotRow;
use serde::{Deserialize, Serialize};

/// One ground-truth box of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GtBox {
    /// Object identity.
    pub id: u64,
    /// Extent in the image, clipped to the image.
    pub bbox: BBox,
    /// Fraction of the object's whole (unclipped) box that is seen: inside the image and not hidden by
    /// nearer objects, in `[0, 1]`.
    pub visibility: f64,
}

impl Scene {
    /// Unclipped image box of object `i` at frame `k`.
    pub(super) fn image_box(&self, i: usize, k: u32) -> Option<BBox> {
        let b = self.objects[i].world_box(k as i64)?;
        let (x1, y1) = self.world_to_image(k, b.x1, b.y1);
        let (x2, y2) = self.world_to_image(k, b.x2, b.y2);
        Some(BBox::new(x1, y1, x2, y2))
    }

    /// Image box of occluder `j` at frame `k` (unclipped).
    pub(super) fn occluder_box(&self, j: usize, k: u32) -> BBox {
        let r = &self.occluders[j].rect;
        let (x1, y1) = self.world_to_image(k, r.x1, r.y1);
        let (x2, y2) = self.world_to_image(k, r.x2, r.y2);
        BBox::new(x1, y1, x2, y2)
    }

    fn clip(&self, b: &BBox) -> Option<BBox> {
        let c = BBox::new(
            b.x1.max(0.0),
            b.y1.max(0.0),
            b.x2.min(self.cfg.width as f64),
            b.y2.min(self.cfg.height as f64),
        );
        // Slivers under one pixel are not visible objects.
        (c.x2 - c.x1 >= 1.0 && c.y2 - c.y1 >= 1.0).then_some(c)
    }

    /// Ground truth of frame `k` (0-based): every object whose clipped box is at least one pixel wide and
    /// high, in id order, with its visibility (occluders hide what is behind them like nearer objects do).
    pub fn gt(&self, k: u32) -> Vec<GtBox> {
        let occluders: Vec<BBox> = (0..self.occluders.len())
            .map(|j| self.occluder_box(j, k))
            .collect();
        // Clipped boxes in drawing order (far to near).
        let drawn: Vec<(usize, BBox, f64)> = self
            .order
            .iter()
            .filter_map(|&i| {
                let whole = self.image_box(i, k)?;
                Some((i, self.clip(&whole)?, whole.width() * whole.height()))
            })
            .collect();
        let mut out: Vec<GtBox> = drawn
            .iter()
            .enumerate()
            .map(|(pos, (i, b, whole_area))| {
                let front: Vec<BBox> = drawn[pos + 1..]
                    .iter()
                    .map(|(_, f, _)| f)
                    .chain(&occluders)
                    .filter_map(|f| intersect(b, f))
                    .collect();
                let hidden = union_area(&front);
                let seen = b.width() * b.height() - hidden;
                GtBox {
                    id: self.objects[*i].id,
                    bbox: *b,
                    visibility: (seen / whole_area).clamp(0.0, 1.0),
                }
            })
            .collect();
        out.sort_by_key(|g| g.id);
        out
    }

    /// All ground truth as MOTChallenge rows (frames 1-based; conf 1, or 0 for a fully hidden object so
    /// evaluation ignores it; class 1; visibility).
    pub fn gt_rows(&self) -> Vec<MotRow> {
        let mut rows = Vec::new();
        for k in 0..self.cfg.frames {
            for g in self.gt(k) {
                rows.push(MotRow {
                    frame: k + 1,
                    id: g.id as i64,
                    bbox: g.bbox,
                    conf: if g.visibility > 0.0 { 1.0 } else { 0.0 },
                    class: 1,
                    visibility: g.visibility,
                    world: [-1.0; 3],
                });
            }
        }
        rows
    }
}

impl Scene {
    /// Detections made from the ground truth, as a perfect detector that sees only what is visible would
    /// report them: one row per box at least `min_visibility` visible (frames 1-based, id -1), its whole
    /// (clipped) ground-truth box with each edge moved by a uniform draw in `[-jitter, jitter]` times the
    /// box's width (left, right) or height (top, bottom), and score `0.6 + 0.4 * visibility`, the way a
    /// detector's confidence falls as less of an object is seen. The jitter is a hash of the scene's seed,
    /// the frame and the id, so the rows are the same on every run. `min_visibility` must lie in `[0, 1]`
    /// and `jitter` in `[0, 0.2]` (larger moves could turn a box inside out).
    pub fn detection_rows(&self, min_visibility: f64, jitter: f64) -> Result<Vec<MotRow>> {
        if !(0.0..=1.0).contains(&min_visibility) {
            return Err(Error::config(format!(
                "scene detections: the minimum visibility must be between 0 and 1, found {min_visibility}"
            )));
        }
        if !(0.0..=0.2).contains(&jitter) {
            return Err(Error::config(format!(
                "scene detections: the jitter must be between 0 and 0.2, found {jitter}"
            )));
        }
        let seed = crate::rng::mix(self.cfg.seed ^ 0x6465_7465_6374_696F);
        let mut rows = Vec::new();
        for k in 0..self.cfg.frames {
            for g in self.gt(k) {
                if g.visibility <= 0.0 || g.visibility < min_visibility {
                    continue;
                }
                let (bw, bh) = (g.bbox.width(), g.bbox.height());
                let d = |edge: i64| {
                    let u = crate::rng::hash_unit(seed, k as i64, g.id as i64, edge);
                    jitter * (2.0 * u - 1.0)
                };
                let b = BBox::new(
                    g.bbox.x1 + d(0) * bw,
                    g.bbox.y1 + d(1) * bh,
                    g.bbox.x2 + d(2) * bw,
                    g.bbox.y2 + d(3) * bh,
                );
                rows.push(MotRow::result(k + 1, -1, b, 0.6 + 0.4 * g.visibility));
            }
        }
        Ok(rows)
    }
}

fn intersect(a: &BBox, b: &BBox) -> Option<BBox> {
    let c = BBox::new(
        a.x1.max(b.x1),
        a.y1.max(b.y1),
        a.x2.min(b.x2),
        a.y2.min(b.y2),
    );
    (c.x2 > c.x1 && c.y2 > c.y1).then_some(c)
}

/// Exact area of a union of rectangles by coordinate compression (the lists here are a few boxes long).
fn union_area(rects: &[BBox]) -> f64 {
    if rects.is_empty() {
        return 0.0;
    }
    let mut xs: Vec<f64> = rects.iter().flat_map(|r| [r.x1, r.x2]).collect();
    let mut ys: Vec<f64> = rects.iter().flat_map(|r| [r.y1, r.y2]).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    ys.sort_by(f64::total_cmp);
    ys.dedup();
    let mut area = 0.0;
    for xw in xs.windows(2) {
        for yw in ys.windows(2) {
            let (mx, my) = ((xw[0] + xw[1]) / 2.0, (yw[0] + yw[1]) / 2.0);
            if rects
                .iter()
                .any(|r| r.x1 <= mx && mx <= r.x2 && r.y1 <= my && my <= r.y2)
            {
                area += (xw[1] - xw[0]) * (yw[1] - yw[0]);
            }
        }
    }
    area
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_area_of_overlapping_rectangles() {
        let a = BBox::new(0.0, 0.0, 2.0, 2.0);
        let b = BBox::new(1.0, 1.0, 3.0, 3.0);
        assert_eq!(union_area(&[a, b]), 7.0);
        assert_eq!(union_area(&[a, a]), 4.0);
        assert_eq!(union_area(&[]), 0.0);
    }
}
