//! Association speed on KITTI: CenterTrack's greedy centre matching beside ByteTrack's two IoU
//! assignments, both on the PointRCNN Car detections of the 11 KITTI val sequences (3,908 frames),
//! detections preloaded and grouped by frame, fresh trackers per sequence, `update` calls only.
//!
//! `cargo bench --bench kitti_association` runs criterion, then prints frames/s of each (best of 20
//! passes, wall clock and the thread's CPU time) and their ratio side by side. With
//! `KESTREL_BENCH_PASSES=N` it only runs N plain passes of each (`KESTREL_BENCH_ONLY=NAME`: of one), for
//! `valgrind --tool=callgrind --toggle-collect=...update...`, whose instruction counts do not depend on
//! other load on the machine (docs/driving.md has the command).
//! Needs the shared data (`$KESTREL_SHARED_DATA`, else `../shared/data`); without it, skipped.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use kestrel::io::kitti::read_kitti_seqmap;
use kestrel::io::kitti_dets::{SequenceDetections, read_seqmap_detections};
use kestrel::trackers::kitti::kitti_defaults;
use kestrel::trackers::{TrackerConfig, TrackerKind};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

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

/// Runs every sequence once with a fresh tracker; returns the number of frames.
fn run(seqs: &[SequenceDetections], cfg: &TrackerConfig) -> u64 {
    let mut frames = 0;
    for s in seqs {
        let mut t = cfg.build();
        for f in 0..s.n_frames {
            black_box(t.update(black_box(s.get(f))).len());
            frames += 1;
        }
    }
    frames
}

fn configs() -> [(&'static str, TrackerConfig); 3] {
    let mut ct = kitti_defaults(TrackerKind::CenterTrack);
    for (k, v) in [
        ("track_thresh", "3"),
        ("new_thresh", "3"),
        ("offset", "kalman"),
    ] {
        ct.set(k, v).expect("centertrack parameter");
    }
    [
        ("centertrack", kitti_defaults(TrackerKind::CenterTrack)),
        ("centertrack-b", ct),
        ("bytetrack", kitti_defaults(TrackerKind::ByteTrack)),
    ]
}

fn kitti(c: &mut Criterion) {
    let Some(data) = data_dir() else {
        eprintln!("SKIPPED: shared data not found (set KESTREL_SHARED_DATA)");
        return;
    };
    let root = data.join("KITTI/tracking");
    let seqmap = root.join("evaluate_tracking.seqmap.val");
    let entries = read_kitti_seqmap(&seqmap).expect("seqmap");
    let seqs = read_seqmap_detections(
        &[root.join("detections/pointrcnn_Car_val")],
        &entries,
        &seqmap,
    )
    .expect("PointRCNN Car detections");
    let configs = configs();
    if let Some(n) = std::env::var("KESTREL_BENCH_PASSES")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
    {
        let only = std::env::var("KESTREL_BENCH_ONLY").ok();
        for (name, cfg) in &configs {
            if only.as_deref().is_some_and(|o| o != *name) {
                continue;
            }
            let mut frames = 0;
            for _ in 0..n {
                frames += run(&seqs, cfg);
            }
            println!("{name}: {frames} frames");
        }
        return;
    }

    let frames: u64 = seqs.iter().map(|s| s.n_frames as u64).sum();
    let mut group = c.benchmark_group("kitti_association");
    group.throughput(Throughput::Elements(frames));
    for (name, cfg) in &configs {
        group.bench_with_input(BenchmarkId::new(*name, "car_val"), &seqs, |b, seqs| {
            b.iter(|| run(seqs, cfg))
        });
    }
    group.finish();

    // Best of 20 full passes: wall clock and the thread's own CPU time (Linux schedstat), which leaves out
    // the time the thread waited for a core on a shared machine.
    let mut cpu_fps = Vec::new();
    for (name, cfg) in &configs {
        let (mut best_wall, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..20 {
            let (t0, c0) = (Instant::now(), thread_cpu_seconds());
            run(&seqs, cfg);
            best_wall = best_wall.min(t0.elapsed().as_secs_f64());
            if let (Some(a), Some(b)) = (c0, thread_cpu_seconds()) {
                best_cpu = best_cpu.min(b - a);
            }
        }
        let fps = frames as f64 / best_cpu;
        cpu_fps.push(fps);
        println!(
            "{name:>14} car_val: {frames} frames, wall {:.3} ms = {:.0} frames/s, CPU {:.3} ms = {fps:.0} frames/s",
            best_wall * 1e3,
            frames as f64 / best_wall,
            best_cpu * 1e3,
        );
    }
    println!(
        "centertrack / bytetrack (CPU frames/s): {:.2} (reference settings), {:.2} (PointRCNN settings, Kalman)",
        cpu_fps[0] / cpu_fps[2],
        cpu_fps[1] / cpu_fps[2]
    );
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
    targets = kitti
}
criterion_main!(benches);
