//! CenterTrack's offset (c): the flow module's median point motion moves each detection back to the
//! previous frame, so an object that jumps farther than its radius (its box's square root of area) keeps
//! its identity, where offset (a) starts a new one.
use kestrel::flow::{GrayImage, Pyramid};
use kestrel::trackers::centertrack::FlowOffsets;
use kestrel::trackers::{CenterTrack, CenterTrackParams, Tracker};
use kestrel::{BBox, Detection};

const W: usize = 640;
const H: usize = 360;

/// A flat grey frame (large enough for 3 pyramid levels above a 21 px window) with a 40 x 40 random texture (the same in every frame) at `(x, y)`.
fn frame(x: usize, y: usize) -> GrayImage {
    let mut img = GrayImage::filled(W, H, 90);
    let mut state = 0x2545_f491_u32;
    for dy in 0..40 {
        for dx in 0..40 {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            img.data[(y + dy) * W + x + dx] = 30 + (state % 200) as u8;
        }
    }
    img
}

fn det(x: f64, y: f64) -> Detection {
    Detection::with_class(BBox::new(x, y, x + 40.0, y + 40.0), 0.9, 2)
}

#[test]
fn flow_offsets_follow_a_jump_beyond_the_radius() {
    // 50 px to the right and 6 down: 50² + 6² = 2536 > 1600 = the box area.
    let (a, b) = (frame(20, 30), frame(70, 36));
    let (mut pa, mut pb) = (Pyramid::new(), Pyramid::new());
    pa.build(&a, 3);
    pb.build(&b, 3);
    let dets = [det(70.0, 36.0)];
    let mut flow = FlowOffsets::default();
    let mut offsets = Vec::new();
    flow.compute(&pa, &pb, &dets, &mut offsets);
    assert_eq!(offsets.len(), 1);
    let [ox, oy] = offsets[0];
    assert!(
        (ox + 50.0).abs() < 0.5 && (oy + 6.0).abs() < 0.5,
        "{offsets:?}"
    );

    let mut with_flow = CenterTrack::new(CenterTrackParams::default());
    let mut without = CenterTrack::new(CenterTrackParams::default());
    assert_eq!(with_flow.update(&[det(20.0, 30.0)])[0].id, 1);
    assert_eq!(without.update(&[det(20.0, 30.0)])[0].id, 1);
    assert_eq!(with_flow.update_with_offsets(&dets, &offsets)[0].id, 1);
    assert_eq!(without.update(&dets)[0].id, 2);

    // A box over flat background has no points: offset 0, offset (a).
    let mut none = Vec::new();
    flow.compute(&pa, &pb, &[det(150.0, 70.0)], &mut none);
    assert_eq!(none, vec![[0.0, 0.0]]);
}
