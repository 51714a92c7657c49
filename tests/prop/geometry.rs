//! Box conversions round-trip, and IoU is symmetric, within [0, 1], and 1 for a box with itself, in both
//! pixel conventions; the trackers' vectorised IoU cost equals `BBox::iou`.

use kestrel::BBox;
use kestrel::geometry::PixelConvention;
use kestrel::trackers::Matcher;
use proptest::prelude::*;

const CONVENTIONS: [PixelConvention; 2] = [PixelConvention::Continuous, PixelConvention::Inclusive];

/// Boxes with finite corners in order: positions within ±1e5 px, sizes from 0 (zero area) to 1e5,
/// with exact small integers often (the ties and touching edges of real detections).
fn any_box() -> impl Strategy<Value = BBox> {
    let coord = prop_oneof![(-1.0e5..1.0e5f64), (-50i32..50).prop_map(f64::from),];
    let size = prop_oneof![(0.0..1.0e5f64), (0i32..20).prop_map(f64::from), Just(0.0),];
    (coord.clone(), coord, size.clone(), size).prop_map(|(x, y, w, h)| BBox::from_tlwh(x, y, w, h))
}

/// Boxes with a positive width and height (for the ratios w / h).
fn positive_box() -> impl Strategy<Value = BBox> {
    (
        -1.0e5..1.0e5f64,
        -1.0e5..1.0e5f64,
        1.0e-2..1.0e5f64,
        1.0e-2..1.0e5f64,
    )
        .prop_map(|(x, y, w, h)| BBox::from_tlwh(x, y, w, h))
}

/// `a` and `b` agree to a few ulps of the box's magnitude.
fn close(a: &BBox, b: &BBox) -> bool {
    let scale = a
        .xyxy()
        .iter()
        .chain(&b.xyxy())
        .fold(1.0f64, |m, v| m.max(v.abs()));
    a.xyxy()
        .iter()
        .zip(b.xyxy())
        .all(|(x, y)| (x - y).abs() <= 1e-12 * scale)
}

proptest! {
    #[test]
    fn conversions_round_trip(b in any_box()) {
        let [l, t, w, h] = b.tlwh();
        prop_assert!(close(&BBox::from_tlwh(l, t, w, h), &b), "tlwh {:?}", b);
        let [x1, y1, x2, y2] = b.xyxy();
        prop_assert_eq!(BBox::from_xyxy(x1, y1, x2, y2), b);
        let [cx, cy, w, h] = b.cxcywh();
        prop_assert!(close(&BBox::from_cxcywh(cx, cy, w, h), &b), "cxcywh {:?}", b);
        prop_assert!(w >= 0.0 && h >= 0.0);
    }

    #[test]
    fn ratio_conversions_round_trip(b in positive_box()) {
        let [cx, cy, a, h] = b.xyah();
        prop_assert!(close(&BBox::from_xyah(cx, cy, a, h), &b), "xyah {:?}", b);
        let [u, v, s, r] = b.uvsr();
        // Width = sqrt(s * r) loses about half the digits of a very flat box's area: 1e-9 relative.
        let back = BBox::from_uvsr(u, v, s, r);
        let tol = 1e-9 * (b.width() + b.height() + b.x1.abs() + b.y1.abs());
        for (x, y) in back.xyxy().iter().zip(b.xyxy()) {
            prop_assert!((x - y).abs() <= tol, "uvsr {:?} -> {:?}", b, back);
        }
    }

    #[test]
    fn iou_symmetric_in_unit_range(a in any_box(), b in any_box()) {
        for conv in CONVENTIONS {
            let ab = a.iou(&b, conv);
            prop_assert_eq!(ab.to_bits(), b.iou(&a, conv).to_bits(), "{:?}", conv);
            prop_assert!((0.0..=1.0).contains(&ab), "IoU {} of {:?} {:?} ({:?})", ab, a, b, conv);
            let te = kestrel::eval::box_iou(&a, &b);
            prop_assert!((0.0..=1.0).contains(&te), "TrackEval IoU {}", te);
            prop_assert_eq!(te.to_bits(), kestrel::eval::box_iou(&b, &a).to_bits());
        }
    }

    #[test]
    fn iou_of_a_box_with_itself_is_one(b in any_box()) {
        // Inclusive areas are never 0, so every box overlaps itself fully there.
        prop_assert_eq!(b.iou(&b, PixelConvention::Inclusive), 1.0);
        let positive = b.width() > 0.0 && b.height() > 0.0;
        prop_assert_eq!(b.iou(&b, PixelConvention::Continuous), if positive { 1.0 } else { 0.0 });
        // A shifted copy overlaps less (or not at all).
        let moved = b.translated(b.width() / 2.0 + 1.0, 0.0);
        prop_assert!(b.iou(&moved, PixelConvention::Continuous) < 1.0);
    }

    #[test]
    fn iou_cost_matrix_equals_pairwise_iou(
        rows in prop::collection::vec(any_box(), 0..6),
        cols in prop::collection::vec(any_box(), 0..6),
    ) {
        let mut m = Matcher::new();
        for conv in CONVENTIONS {
            m.iou_cost(&rows, &cols, conv, None);
            for (i, a) in rows.iter().enumerate() {
                for (j, b) in cols.iter().enumerate() {
                    prop_assert_eq!(m.cost.get(i, j), 1.0 - a.iou(b, conv), "({}, {}) {:?}", i, j, conv);
                }
            }
        }
    }
}
