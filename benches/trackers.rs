//! Tracker throughput (association only: detections preloaded, no file I/O), frames per second on one core.
//!
//! `cargo bench --bench trackers` runs SORT, ByteTrack and OC-SORT (MOT17 ablation settings) over the 7 MOT17
//! val-half detection files (2,652 frames) and over the crowded MOT17-04 alone (524 frames), each
//! iteration with fresh trackers, and prints frames/s. Needs the shared data (`$KESTREL_SHARED_DATA`, else
//! `../shared/data`); without it the benchmarks are skipped with a message.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use kestrel::io::mot::{DetOptions, FrameDets, read_detections};
use kestrel::trackers::{
    ByteTrack, ByteTrackParams, OcSort, OcSortParams, Sort, SortParams, Tracker,
};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

const VAL_HALF: [(&str, u32); 7] = [
    ("MOT17-02-FRCNN", 30),
    ("MOT17-04-FRCNN", 30),
    ("MOT17-05-FRCNN", 14),
    ("MOT17-09-FRCNN", 30),
    ("MOT17-10-FRCNN", 30),
    ("MOT17-11-FRCNN", 30),
    ("MOT17-13-FRCNN", 25),
];

/// Builds a fresh tracker for a sequence.
type MakeTracker<'a> = &'a dyn Fn(&Seq) -> Box<dyn Tracker>;

struct Seq {
    dets: FrameDets,
    buffer: u32,
}

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("KESTREL_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            std::env::var_os("CARGO_MANIFEST_DIR")
                .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
                .join("../shared/data")
        });
    dir.join("MANIFEST.md").is_file().then_some(dir)
}

fn bytetrack_params(buffer: u32) -> ByteTrackParams {
    ByteTrackParams {
        track_thresh: 0.6,
        match_thresh: 0.9,
        track_buffer: buffer,
        min_box_area: 100.0,
        ..Default::default()
    }
}

/// Runs every sequence once with a fresh tracker; returns the number of frames.
fn run(seqs: &[Seq], make: MakeTracker) -> u64 {
    let mut frames = 0;
    for s in seqs {
        let mut t = make(s);
        for f in s.dets.frames() {
            black_box(t.update(black_box(s.dets.get(f))).len());
            frames += 1;
        }
    }
    frames
}

fn trackers(c: &mut Criterion) {
    let Some(data) = data_dir() else {
        eprintln!("SKIPPED: shared data not found (set KESTREL_SHARED_DATA)");
        return;
    };
    let load = |name: &str, buffer: u32| Seq {
        dets: read_detections(
            &data.join(format!("MOT17/val_half/{name}/det/det.txt")),
            &DetOptions::default(),
        )
        .expect("val-half detections"),
        buffer,
    };
    let val_half: Vec<Seq> = VAL_HALF.iter().map(|&(n, b)| load(n, b)).collect();
    let mot04 = vec![load("MOT17-04-FRCNN", 30)];
    let sets: [(&str, &[Seq]); 2] = [("val_half", &val_half), ("MOT17-04", &mot04)];
    let kinds: [(&str, MakeTracker); 3] = [
        ("bytetrack", &|s: &Seq| {
            Box::new(ByteTrack::new(bytetrack_params(s.buffer)))
        }),
        ("sort", &|_: &Seq| {
            Box::new(Sort::new(SortParams::default()))
        }),
        ("ocsort", &|_: &Seq| {
            Box::new(OcSort::new(OcSortParams::default()))
        }),
    ];

    let mut group = c.benchmark_group("trackers");
    for (set_name, seqs) in sets {
        let frames: u64 = seqs.iter().map(|s| s.dets.frames().count() as u64).sum();
        group.throughput(Throughput::Elements(frames));
        for (kind, make) in kinds {
            group.bench_with_input(BenchmarkId::new(kind, set_name), &seqs, |b, seqs| {
                b.iter(|| run(seqs, make))
            });
        }
    }
    group.finish();

    // A plain summary in frames/s (best of 20 full passes), for reports and scripts. On a shared machine
    // the wall clock includes time the benchmark thread waited for a core, so the thread's own CPU time
    // (Linux schedstat) is printed too.
    for (set_name, seqs) in sets {
        for (kind, make) in kinds {
            let (mut best_wall, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
            let mut frames = 0;
            for _ in 0..20 {
                let (t0, c0) = (Instant::now(), thread_cpu_seconds());
                frames = run(seqs, make);
                best_wall = best_wall.min(t0.elapsed().as_secs_f64());
                if let (Some(a), Some(b)) = (c0, thread_cpu_seconds()) {
                    best_cpu = best_cpu.min(b - a);
                }
            }
            let cpu = if best_cpu.is_finite() && best_cpu > 0.0 {
                format!(
                    ", CPU time {:.3} ms = {:.0} frames/s",
                    best_cpu * 1e3,
                    frames as f64 / best_cpu
                )
            } else {
                String::new()
            };
            println!(
                "{kind:>9} {set_name:>9}: {frames} frames, wall {:.3} ms = {:.0} frames/s{cpu}",
                best_wall * 1e3,
                frames as f64 / best_wall
            );
        }
    }
}

/// CPU time of the calling thread (`/proc/thread-self/schedstat`, nanoseconds on the CPU), if available.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

criterion_group! {
    name = benches;
    // No plots: they need system fonts, and the figures are what matters here.
    config = Criterion::default().without_plots();
    targets = trackers
}
criterion_main!(benches);
