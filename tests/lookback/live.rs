//! The look-back loop stepped one frame at a time (`LiveTracker`, through `streams::LookbackStream`'s
//! fixed-stride detector) gives the virtual clock's tracks, frame for frame, on a rendered scene.

use kestrel::flow::{GrayImage, Pyramid, rgb_to_gray};
use kestrel::lookback::{
    Clock, FrameProvider, LiveTracker, LookbackParams, Mode, PyramidHistory, RunConfig,
    SimulatedDetector, SimulatedParams, run_virtual,
};
use kestrel::scene::{Scene, SceneConfig};
use kestrel::streams::LookbackStream;
use kestrel::types::Detection;

/// A scene's frames, grey and as pyramids, held in memory.
struct Frames {
    gray: Vec<GrayImage>,
    pyramids: Vec<Pyramid>,
}

impl PyramidHistory for Frames {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        self.pyramids.get(k)
    }
}

impl FrameProvider for Frames {
    fn len(&self) -> usize {
        self.pyramids.len()
    }
    fn load(&mut self, _k: usize) -> kestrel::Result<()> {
        Ok(())
    }
    fn image(&self, _k: usize) -> Option<&image::RgbImage> {
        None
    }
}

fn scene_frames(n: u32, levels: usize) -> (Frames, SimulatedDetector) {
    let cfg = SceneConfig {
        width: 320,
        height: 240,
        frames: n,
        objects: 6,
        seed: 11,
        ..SceneConfig::default()
    };
    let scene = Scene::new(&cfg).unwrap();
    let (mut gray, mut pyramids) = (Vec::new(), Vec::new());
    for k in 0..n {
        let mut g = GrayImage::new();
        rgb_to_gray(&scene.frame(k), &mut g);
        let mut p = Pyramid::new();
        p.build(&g, levels);
        gray.push(g);
        pyramids.push(p);
    }
    let gt = (0..n)
        .map(|k| scene.gt(k).into_iter().map(|g| g.bbox).collect())
        .collect();
    let det = SimulatedDetector::new(gt, 320.0, 240.0, SimulatedParams::default()).unwrap();
    (Frames { gray, pyramids }, det)
}

#[test]
fn a_lookback_stream_gives_the_virtual_clocks_tracks() {
    let n = 60;
    let params = LookbackParams::default();
    let (mut frames, mut det) = scene_frames(n, params.lk.max_level);
    let answers: Vec<Vec<Detection>> = (0..n as usize).map(|k| det.frame(k)).collect();
    let mut compared = 0;
    for mode in [
        Mode::Lookback,
        Mode::LookbackPlus,
        Mode::MotionOff,
        Mode::RoiEveryFrame,
        Mode::FullFrameFlow,
    ] {
        for skip in [0u32, 2, 4] {
            let cfg = RunConfig::new(
                mode,
                skip,
                Clock::Virtual {
                    fps: 30.0,
                    detector_ms: None,
                },
            );
            let virt = run_virtual(&mut frames, &mut det, &cfg).unwrap();
            assert_eq!(virt.frames.len(), n as usize);
            let mut live = LookbackStream::new(mode, params.clone(), 30.0, skip as usize).unwrap();
            for (k, g) in frames.gray.iter().enumerate() {
                live.step(g, |j| &answers[j]).unwrap();
                let want = &virt.frames[k];
                assert_eq!(want.frame, k);
                assert_eq!(
                    live.output(),
                    want.tracks.as_slice(),
                    "{} skip {skip} frame {k}",
                    mode.name()
                );
                compared += want.tracks.len();
            }
            // The same frames were looked at: every (skip + 1)-th, the last ones unanswered.
            let stride = skip as usize + 1;
            let looked: Vec<usize> = (0..n as usize - stride).step_by(stride).collect();
            assert_eq!(virt.detector_frames, looked, "{} skip {skip}", mode.name());
        }
    }
    // Real tracks were compared, not empty frames.
    assert!(compared > 15 * 60 * 4, "{compared}");
}

#[test]
fn a_live_tracker_refuses_answers_from_the_future_and_a_delayed_mode() {
    let mut live = LiveTracker::new(Mode::Lookback, LookbackParams::default(), 30.0, 3).unwrap();
    let frame = GrayImage::filled(64, 48, 9);
    let none: [(usize, &[Detection]); 0] = [];
    for _ in 0..5 {
        live.step(&frame, false, none).unwrap();
    }
    // Frame 5 is being read: answers for frames 2..=4 are marched exactly, 1 through what is held, and
    // one for frame 5 or later is refused.
    assert!(live.marches_exactly(2) && live.marches_exactly(4));
    assert!(!live.marches_exactly(1) && !live.marches_exactly(5));
    for j in [5, 6] {
        let e = live.step(&frame, false, [(j, &[][..])]).unwrap_err();
        let want =
            format!("an answer for frame {j} while frame 5 is read: expected a frame read before");
        assert!(e.to_string().contains(&want), "{e}");
    }
    let e = live
        .step(&GrayImage::filled(32, 48, 9), false, none)
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("frame 5: expected the first frame's size 64x48, found 32x48"),
        "{e}"
    );
    assert_eq!(live.frames_read(), 5, "a refused step reads nothing");
    let e = LiveTracker::new(Mode::InterpDelayed, LookbackParams::default(), 30.0, 3).unwrap_err();
    assert!(
        e.to_string().contains("interp-delayed outputs frames late"),
        "{e}"
    );
    let e = LiveTracker::new(Mode::Lookback, LookbackParams::default(), 30.0, 65).unwrap_err();
    assert!(
        e.to_string()
            .contains("at most the motion log's history (64) frames, found 65"),
        "{e}"
    );
    assert!(LiveTracker::new(Mode::Lookback, LookbackParams::default(), f64::NAN, 3).is_err());
}
