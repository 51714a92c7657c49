//! `kestrel flow` and `kestrel bench flow`.

use anyhow::Context;
use kestrel::flow::{
    CornerParams, CornerWorkspace, FlowRow, GrayImage, LkParams, LkResult, LkWorkspace, Point2,
    Pyramid, SequenceTracker, good_features_to_track, load_frame, read_points_csv, track_points,
    write_flow_csv,
};
use std::path::PathBuf;
use std::time::Instant;

/// Lucas-Kanade flags (defaults = OpenCV's `calcOpticalFlowPyrLK`).
#[derive(Debug, Clone, clap::Args)]
pub struct LkFlags {
    /// Side of the square LK window, pixels.
    #[arg(long, default_value_t = 21, value_parser = clap::value_parser!(u16).range(3..=1001))]
    pub win_size: u16,
    /// Pyramid levels above the base image (0 = no pyramid).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(0..=16))]
    pub max_level: u8,
    /// Iterations per pyramid level.
    #[arg(long, default_value_t = 30)]
    pub max_iters: u32,
    /// Stop iterating when a step is shorter than this (pixels).
    #[arg(long, default_value_t = 0.01, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    pub epsilon: f64,
    /// Lose points whose gradient matrix' smaller eigenvalue / window area is below this.
    #[arg(long, default_value_t = 1e-4, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    pub min_eig: f64,
    /// Forward-backward check: lose points that do not come back within this many pixels (off by default).
    #[arg(long, value_parser = crate::cli::finite_f32, allow_negative_numbers = true)]
    pub fb_threshold: Option<f32>,
}

impl LkFlags {
    fn params(&self) -> LkParams {
        LkParams {
            win_size: self.win_size as usize,
            max_level: self.max_level as usize,
            max_iters: self.max_iters,
            epsilon: self.epsilon,
            min_eig_threshold: self.min_eig,
            fb_threshold: self.fb_threshold,
        }
    }
}

/// Corner flags (defaults = OpenCV's `goodFeaturesToTrack` as its samples call it).
#[derive(Debug, Clone, clap::Args)]
pub struct CornerFlags {
    /// Minimum corner response relative to the strongest corner.
    #[arg(long, default_value_t = 0.01, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    pub quality: f64,
    /// Minimum distance between corners, pixels.
    #[arg(long, default_value_t = 7.0, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    pub min_distance: f64,
    /// Side of the box the structure tensor is summed over.
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u16).range(1..=255))]
    pub block_size: u16,
    /// Use the Harris response instead of Shi-Tomasi's minimum eigenvalue.
    #[arg(long)]
    pub harris: bool,
    /// Harris' k.
    #[arg(long, default_value_t = 0.04, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub harris_k: f64,
}

impl CornerFlags {
    fn params(&self, max_corners: usize) -> CornerParams {
        CornerParams {
            max_corners,
            quality_level: self.quality,
            min_distance: self.min_distance,
            block_size: self.block_size as usize,
            use_harris: self.harris,
            harris_k: self.harris_k,
        }
    }
}

/// Flags of `kestrel flow`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("start").required(true).args(["points", "corners"])))]
pub struct Args {
    /// Folder of frames (jpg/png/bmp), taken in file-name order and numbered from 1.
    #[arg(long, value_parser = crate::cli::frames_dir_only)]
    pub frames: PathBuf,
    /// CSV of start points `x,y` in frame 1 (0-based pixels, pixel centres at integers; header optional).
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// Instead of --points: detect this many Shi-Tomasi corners in frame 1 and track them.
    #[arg(long)]
    pub corners: Option<usize>,
    /// Output CSV `frame,point,x,y,status,err`: one row per point for every frame after the first.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub lk: LkFlags,
    #[command(flatten)]
    pub corner: CornerFlags,
}

/// Runs `kestrel flow`.
pub fn run(args: Args) -> anyhow::Result<()> {
    super::check_outputs(&[Some(&args.out)])?;
    let frames = super::frame_files(&args.frames, None, 2)?;
    let mut img = GrayImage::new();
    load_frame(&frames[0], &mut img)?;
    let start: Vec<Point2> = match (&args.points, args.corners) {
        (Some(p), _) => {
            let pts = read_points_csv(p)?;
            // Followed as OpenCV follows them (lost at once), but said: usually a coordinate mix-up.
            let (w, h) = (img.width as f32, img.height as f32);
            let outside = pts
                .iter()
                .filter(|q| !(q.x >= 0.0 && q.y >= 0.0 && q.x <= w - 1.0 && q.y <= h - 1.0))
                .count();
            if outside > 0 {
                eprintln!(
                    "note: {}: {outside} of {} points lie outside the {}x{} frame and will be lost",
                    p.display(),
                    pts.len(),
                    img.width,
                    img.height
                );
            }
            pts
        }
        (None, Some(n)) => {
            let mut out = Vec::new();
            good_features_to_track(
                &img,
                &args.corner.params(n),
                None,
                &mut CornerWorkspace::default(),
                &mut out,
            );
            out
        }
        (None, None) => unreachable!("clap requires one of them"),
    };
    let first_size = (img.width, img.height);
    let mut tracker = SequenceTracker::new(args.lk.params(), &img, start.clone());
    let mut rows = Vec::with_capacity(start.len() * (frames.len() - 1));
    let mut step = Vec::new();
    let bar = super::progress::bar("flow", Some(frames.len() as u64 - 1), "frames", true);
    for (k, path) in frames.iter().enumerate().skip(1) {
        load_frame(path, &mut img)?;
        if (img.width, img.height) != first_size {
            anyhow::bail!(
                "{}: frame is {}x{}, but frame 1 ({}) has another size",
                path.display(),
                img.width,
                img.height,
                frames[0].display()
            );
        }
        tracker.step(&img, &mut step);
        for (i, r) in step.iter().enumerate() {
            rows.push(FlowRow {
                frame: k as u32 + 1,
                point: i,
                x: r.point.x,
                y: r.point.y,
                status: r.found,
                err: if r.found { r.err } else { 0.0 },
            });
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    write_flow_csv(&args.out, &rows)?;
    let alive = step.iter().filter(|r| r.found).count();
    eprintln!(
        "{} points through {} frames; {alive} still tracked at the end -> {}",
        start.len(),
        frames.len(),
        args.out.display()
    );
    Ok(())
}

/// Flags of `kestrel bench flow`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Folder of frames; every consecutive pair is one measurement.
    #[arg(long, value_parser = crate::cli::frames_dir_only)]
    pub frames: PathBuf,
    /// Corners detected in the first frame of each pair and tracked into the second.
    #[arg(long, default_value_t = 500)]
    pub points: usize,
    /// Worker threads (1 = single-threaded, the setting compared with OpenCV's `setNumThreads(1)`).
    #[arg(long, default_value_t = 1, value_parser = crate::cli::threads)]
    pub threads: usize,
    /// Calls per pair; the fastest counts (OpenCV's reference was timed as best of 3).
    #[arg(long, default_value_t = 3, value_parser = crate::cli::at_least_one)]
    pub repeats: usize,
    /// Use at most this many pairs (default: all).
    #[arg(long, value_parser = crate::cli::at_least_one)]
    pub max_pairs: Option<usize>,
    /// What to time: `wall` (elapsed time, the protocol) or `cpu` (this thread's CPU time: on a
    /// shared, loaded machine it leaves out the time other processes held the core; single thread only).
    #[arg(long, value_enum, default_value_t = Clock::Wall)]
    pub clock: Clock,
    /// Write the figures as JSON here: {"pairs", "points", "corners_ms", "lk_ms", ...}.
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub lk: LkFlags,
    #[command(flatten)]
    pub corner: CornerFlags,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The clock of `kestrel bench flow`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Clock {
    /// Elapsed (wall-clock) time.
    Wall,
    /// CPU time of the calling thread (Linux `CLOCK_THREAD_CPUTIME_ID`).
    Cpu,
}

#[cfg(target_os = "linux")]
fn thread_cpu_ms() -> f64 {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec (two 64-bit fields on 64-bit Linux) into `ts`.
    unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}

#[cfg(not(target_os = "linux"))]
fn thread_cpu_ms() -> f64 {
    f64::NAN
}

fn best_of(clock: Clock, repeats: usize, mut f: impl FnMut()) -> f64 {
    (0..repeats.max(1))
        .map(|_| match clock {
            Clock::Wall => {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            }
            Clock::Cpu => {
                let t = thread_cpu_ms();
                f();
                thread_cpu_ms() - t
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// Runs `kestrel bench flow`.
///
/// Per consecutive pair (frames decoded beforehand, untimed): `corners_ms` = Shi-Tomasi on the first frame;
/// `lk_ms` = building the second frame's pyramid (levels + derivatives) and tracking the corners into it,
/// the per-frame cost in a stream where each frame's pyramid is built once (the first frame's pyramid was
/// built when it was the second frame of the previous pair). Also reported: `pyramid_ms` (one pyramid),
/// `lk_track_ms` (tracking alone) and `lk_both_pyramids_ms` (both pyramids + tracking: the work one
/// `calcOpticalFlowPyrLK(prevImg, nextImg, ...)` call does). Each is the best of `repeats` calls, then the
/// median over pairs.
pub fn run_bench(args: BenchArgs) -> anyhow::Result<()> {
    super::check_outputs(&[args.json.as_deref()])?;
    let threads = args.threads.max(1);
    if threads > 1 && args.clock == Clock::Cpu {
        anyhow::bail!("--clock cpu measures one thread; use it with --threads 1");
    }
    if args.clock == Clock::Cpu && cfg!(not(target_os = "linux")) {
        anyhow::bail!("--clock cpu needs Linux");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building the thread pool")?;
    pool.install(|| bench_inner(&args, threads))
}

fn bench_inner(args: &BenchArgs, threads: usize) -> anyhow::Result<()> {
    let files = super::frame_files(&args.frames, args.max_pairs.map(|p| p + 1), 2)?;
    let mut frames = Vec::new();
    for f in &files {
        let mut g = GrayImage::new();
        load_frame(f, &mut g)?;
        // As in `kestrel flow`: LK between frames of different sizes would time lost points only.
        if let Some(first) = frames
            .first()
            .filter(|a: &&GrayImage| (a.width, a.height) != (g.width, g.height))
        {
            anyhow::bail!(
                "{}: frame is {}x{}, but frame 1 ({}) is {}x{}",
                f.display(),
                g.width,
                g.height,
                files[0].display(),
                first.width,
                first.height
            );
        }
        frames.push(g);
    }
    let cp = args.corner.params(args.points);
    let lp = args.lk.params();
    let mut cws = CornerWorkspace::default();
    let mut lws = LkWorkspace::default();
    let (mut prev, mut next) = (Pyramid::new(), Pyramid::new());
    let mut corners: Vec<Point2> = Vec::new();
    let mut results: Vec<LkResult> = Vec::new();
    let (mut c_ms, mut lk_ms, mut pyr_ms, mut track_ms, mut both_ms) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut tracked = 0usize;
    let mut total_pts = 0usize;
    let bar = super::progress::bar("bench flow", Some(frames.len() as u64 - 1), "pairs", true);
    for pair in frames.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        c_ms.push(best_of(args.clock, args.repeats, || {
            good_features_to_track(a, &cp, None, &mut cws, &mut corners)
        }));
        prev.build(a, lp.max_level);
        lk_ms.push(best_of(args.clock, args.repeats, || {
            next.build(b, lp.max_level);
            track(threads, &prev, &next, &corners, &lp, &mut lws, &mut results);
        }));
        pyr_ms.push(best_of(args.clock, args.repeats, || {
            next.build(b, lp.max_level)
        }));
        track_ms.push(best_of(args.clock, args.repeats, || {
            track(threads, &prev, &next, &corners, &lp, &mut lws, &mut results)
        }));
        both_ms.push(best_of(args.clock, args.repeats, || {
            prev.build(a, lp.max_level);
            next.build(b, lp.max_level);
            track(threads, &prev, &next, &corners, &lp, &mut lws, &mut results);
        }));
        tracked += results.iter().filter(|r| r.found).count();
        total_pts += corners.len();
        bar.inc(1);
    }
    bar.finish_and_clear();
    let pairs = frames.len() - 1;
    let json = serde_json::json!({
        "implementation": "kestrel",
        "frames": args.frames.display().to_string(),
        "width": frames[0].width,
        "height": frames[0].height,
        "pairs": pairs,
        "points": args.points,
        "threads": threads,
        "repeats": args.repeats,
        "clock": format!("{:?}", args.clock).to_lowercase(),
        "mean_corners": total_pts as f64 / pairs as f64,
        "tracked_fraction": if total_pts > 0 { tracked as f64 / total_pts as f64 } else { 0.0 },
        "corners_ms": median(&mut c_ms),
        "lk_ms": median(&mut lk_ms),
        "pyramid_ms": median(&mut pyr_ms),
        "lk_track_ms": median(&mut track_ms),
        "lk_both_pyramids_ms": median(&mut both_ms),
    });
    println!("{}", serde_json::to_string_pretty(&json)?);
    if let Some(path) = &args.json {
        super::write_json(path, &json)?;
    }
    Ok(())
}

fn track(
    threads: usize,
    prev: &Pyramid,
    next: &Pyramid,
    pts: &[Point2],
    p: &LkParams,
    ws: &mut LkWorkspace,
    out: &mut Vec<LkResult>,
) {
    if threads > 1 {
        kestrel::flow::track_points_par(prev, next, pts, p, out);
    } else {
        track_points(prev, next, pts, p, ws, out);
    }
}
