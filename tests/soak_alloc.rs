//! Flat memory over a long run (issue 18, item 4; the CI version of `kestrel bench soak`): every tracker
//! over 20,000 frames of the seeded crowd (about 2,400 objects appear and leave, so identities keep
//! growing), and the look-back engine over a rendered scene repeated four times, with the heap's live
//! bytes counted by a wrapping global allocator after every frame.
//!
//! Live bytes, not RSS: RSS moves in pages, and the allocator keeps freed pages or returns them as it
//! sees fit, so a leak of a few bytes a frame hides under its steps for thousands of frames, and a page
//! returned late looks like growth. Counted bytes are exact and the same on every run (the inputs are
//! seeded), so the test is not timing- or machine-dependent. Flat means: no frame after the first half
//! holds more live bytes than the most any frame of the first half (after the warm-up) held, and the
//! last frame no more than the first frame after the warm-up plus what the track count explains.

mod counting;
use kestrel::soak::{SoakConfig, Subject, run_soak};
use std::sync::Mutex;
use std::sync::atomic::Ordering;

use counting::LIVE;

/// The test harness runs tests on threads of its own, whose allocations would be counted too: one at a
/// time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Runs a soak and returns the live bytes after every frame (relative to before the run).
fn live_bytes(cfg: &SoakConfig) -> (Vec<isize>, kestrel::soak::SoakReport) {
    let mut samples = vec![0isize; cfg.frames];
    let base = LIVE.load(Ordering::Relaxed);
    let report = run_soak(cfg, &mut |k| {
        samples[k] = LIVE.load(Ordering::Relaxed) - base;
    })
    .unwrap();
    (samples, report)
}

fn assert_flat(name: &str, cfg: &SoakConfig) {
    let (live, r) = live_bytes(cfg);
    let n = cfg.frames;
    let warm = cfg.warmup_frames();
    let first_half_max = *live[warm..n / 2].iter().max().unwrap();
    let second_half_max = *live[n / 2..].iter().max().unwrap();
    let growth = (live[n - 1] - live[warm]) as f64 / (n - warm) as f64;
    eprintln!(
        "{name}: {n} frames, {} objects, largest id {}, live bytes after warm-up {}, first-half max {}, \
         second-half max {}, end {} ({growth:+.3} B/frame)",
        r.objects,
        r.largest_id,
        live[warm],
        first_half_max,
        second_half_max,
        live[n - 1]
    );
    assert!(
        r.largest_id > 20 * r.most_tracks as u64,
        "{name}: identities must keep growing ({} ids, {} tracks at most)",
        r.largest_id,
        r.most_tracks
    );
    assert!(
        second_half_max <= first_half_max,
        "{name}: live bytes grew: second half up to {second_half_max}, first half up to {first_half_max}"
    );
    assert!(
        live[n - 1] <= first_half_max,
        "{name}: {} at the end",
        live[n - 1]
    );
}

#[test]
fn trackers_hold_flat_memory_over_20000_frames() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    for name in ["bytetrack", "sort", "ocsort", "centertrack"] {
        let cfg = SoakConfig::new(name.parse::<Subject>().unwrap(), 20_000);
        assert_flat(name, &cfg);
    }
}

/// The look-back engine over a rendered scene that repeats every 600 frames, four times: the live bytes of
/// the last repeat never exceed the most of the second (the first starts with no tracks from before, so
/// it is not the comparison), and the last frame holds no more than the second repeat's last. A scene
/// that does not repeat cannot tell a leak from buffers that grow to meet a denser stretch later on.
#[test]
fn lookback_engine_holds_flat_memory_over_a_repeating_scene() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    const P: usize = 600;
    for name in ["lookback", "lookback-plus"] {
        let mut cfg = SoakConfig::new(name.parse::<Subject>().unwrap(), 4 * P);
        cfg.scene_size = (128, 72);
        cfg.scene_period = Some(P);
        let (live, r) = live_bytes(&cfg);
        let max_of = |rep: usize| *live[rep * P..(rep + 1) * P].iter().max().unwrap();
        eprintln!(
            "{name}: {} frames, {} objects a repeat, largest id {}, live-byte maxima by repeat {:?}, ends {:?}",
            cfg.frames,
            r.objects,
            r.largest_id,
            (0..4).map(max_of).collect::<Vec<_>>(),
            (1..=4).map(|rep| live[rep * P - 1]).collect::<Vec<_>>()
        );
        assert!(
            r.largest_id > 3 * r.objects,
            "{name}: identities are new in every repeat"
        );
        assert!(
            max_of(3) <= max_of(1),
            "{name}: live bytes grew: up to {} in the fourth repeat, {} in the second",
            max_of(3),
            max_of(1)
        );
        assert!(
            live[4 * P - 1] <= live[2 * P - 1],
            "{name}: {} at the end against {} at the end of the second repeat",
            live[4 * P - 1],
            live[2 * P - 1]
        );
    }
}
