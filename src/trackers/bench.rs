//! Association speed of a tracker on preloaded detections (`kestrel bench track`): frames per second of
//! the trackers' `update` calls alone, over repeated passes with a fresh tracker each, optionally with
//! deterministic random appearance features attached to every detection ([`with_synthetic_embeddings`]),
//! so that appearance trackers can be timed on detection files without features (MOT17 val-half).
//!
//! ```
//! use kestrel::io::mot::FrameDets;
//! use kestrel::trackers::bench::with_synthetic_embeddings;
//! use kestrel::{BBox, Detection};
//! let dets = FrameDets::from_detections(vec![(1, Detection::new(BBox::new(0.0, 0.0, 9.0, 9.0), 0.9))])
//!     .unwrap();
//! let a = with_synthetic_embeddings(&dets, 128, 7).unwrap();
//! let e = a.get(1)[0].embedding.as_ref().unwrap();
//! assert_eq!(e.len(), 128);
//! assert!((e.iter().map(|x| (*x as f64).powi(2)).sum::<f64>() - 1.0).abs() < 1e-6);
//! assert_eq!(a, with_synthetic_embeddings(&dets, 128, 7).unwrap());
//! ```

use super::TrackerConfig;
use super::run::{OutputFilter, Sequence, run_sequence};
use crate::error::{Error, Result};
use crate::io::mot::FrameDets;
use crate::scene::SplitMix64;

/// `dets` with a unit vector of width `dim` on every detection, drawn from one SplitMix64 generator
/// seeded with `seed` in frame order then detection order (independent standard normals by Box-Muller,
/// normalised, stored as f32): the same seed and input give the same vectors.
pub fn with_synthetic_embeddings(dets: &FrameDets, dim: usize, seed: u64) -> Result<FrameDets> {
    if dim == 0 {
        return Err(Error::config(
            "synthetic embeddings need a width of at least 1",
        ));
    }
    let mut rng = SplitMix64::new(seed);
    let mut rows = Vec::with_capacity(dets.len());
    let mut v = vec![0.0f64; dim];
    for (frame, ds) in dets.iter() {
        for d in ds {
            for x in v.iter_mut() {
                // 1 - u lies in (0, 1]: the logarithm stays finite.
                let (u1, u2): (f64, f64) = (1.0 - rng.next_f64(), rng.next_f64());
                *x = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            }
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut d = d.clone();
            d.embedding = Some(v.iter().map(|x| (x / n) as f32).collect());
            rows.push((frame, d));
        }
    }
    FrameDets::from_detections(rows)
}

/// What [`bench_track`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackBench {
    /// Frames per pass (over all sequences).
    pub frames: u64,
    /// Association seconds of each pass.
    pub seconds: Vec<f64>,
}

impl TrackBench {
    /// Frames per second of the fastest pass.
    pub fn best_fps(&self) -> f64 {
        let best = self.seconds.iter().copied().fold(f64::INFINITY, f64::min);
        self.frames as f64 / best
    }

    /// Frames per second of the median pass.
    pub fn median_fps(&self) -> f64 {
        let mut s = self.seconds.clone();
        s.sort_by(f64::total_cmp);
        self.frames as f64 / s[s.len() / 2]
    }
}

/// Runs every sequence `repeat` times (at least once) with a fresh tracker of `config(seq)` and times
/// the `update` calls only ([`run_sequence`]'s association time: no reading, no writing).
pub fn bench_track(
    seqs: &[Sequence],
    repeat: usize,
    config: &dyn Fn(&Sequence) -> Result<TrackerConfig>,
) -> Result<TrackBench> {
    let configs = seqs.iter().map(config).collect::<Result<Vec<_>>>()?;
    let mut out = TrackBench {
        frames: 0,
        seconds: Vec::new(),
    };
    for _ in 0..repeat.max(1) {
        let (mut frames, mut secs) = (0, 0.0);
        for (seq, cfg) in seqs.iter().zip(&configs) {
            let run = run_sequence(cfg, seq, None, &OutputFilter::default(), &mut || {});
            frames += run.frames;
            secs += run.assoc.as_secs_f64();
        }
        out.frames = frames;
        out.seconds.push(secs);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BBox, Detection};

    fn dets() -> FrameDets {
        let d = |x: f64| Detection::new(BBox::from_tlwh(x, 0.0, 10.0, 20.0), 0.9);
        FrameDets::from_detections(vec![(1, d(0.0)), (1, d(50.0)), (3, d(2.0))]).unwrap()
    }

    /// Deterministic per seed, different across seeds, unit length, on every detection; the boxes kept.
    #[test]
    fn synthetic_embeddings() {
        let a = with_synthetic_embeddings(&dets(), 64, 1).unwrap();
        let b = with_synthetic_embeddings(&dets(), 64, 2).unwrap();
        assert_eq!(a.len(), 3);
        let all: Vec<&Detection> = a.iter().flat_map(|(_, d)| d).collect();
        for d in &all {
            let e = d.embedding.as_ref().unwrap();
            let n: f64 = e.iter().map(|x| (*x as f64).powi(2)).sum();
            assert!((n - 1.0).abs() < 1e-6, "{n}");
        }
        assert_ne!(all[0].embedding, all[1].embedding);
        assert_ne!(a.get(1)[0].embedding, b.get(1)[0].embedding);
        assert_eq!(a.get(3)[0].bbox, dets().get(3)[0].bbox);
        // The first draw of SplitMix64(1) decides the first value's sign and size: the same as computed
        // here from the generator directly.
        let mut rng = SplitMix64::new(1);
        let mut v: Vec<f64> = (0..64)
            .map(|_| {
                let (u1, u2): (f64, f64) = (1.0 - rng.next_f64(), rng.next_f64());
                (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            })
            .collect();
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.iter_mut().for_each(|x| *x /= n);
        let want: Vec<f32> = v.iter().map(|x| *x as f32).collect();
        assert_eq!(all[0].embedding.as_deref(), Some(want.as_slice()));
        assert!(with_synthetic_embeddings(&dets(), 0, 1).is_err());
    }

    /// Every pass runs every frame: 3 frames (1..=3, the empty frame 2 included) per pass.
    #[test]
    fn passes_count_frames() {
        let seq = Sequence::new("s", dets(), None);
        let cfg = |_: &Sequence| {
            Ok(TrackerConfig::defaults(
                super::super::TrackerKind::ByteTrack,
            ))
        };
        let b = bench_track(&[seq], 3, &cfg).unwrap();
        assert_eq!((b.frames, b.seconds.len()), (3, 3));
        assert!(b.best_fps() >= b.median_fps());
    }
}
