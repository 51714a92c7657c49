//! `kestrel bench ...`: benchmarks that print figures and write JSON.

use clap::Subcommand;
use kestrel::bench::{
    CrowdParams, TrackTiming, lookback_scene, mot20_crowd, synthetic_crowd, time_tracker,
};
use kestrel::io::mot::{DetOptions, FrameDets, MotRow, WriteOptions, read_detections};
use kestrel::streams::{LookbackStream, PacedRun, StreamPool, run_paced};
use kestrel::trackers::{TrackerKind, TrackerSetup};
use kestrel::viz::plot::{LinePlot, Plot, Series};
use serde_json::json;
use std::path::PathBuf;

/// Benchmarks.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, Subcommand)]
enum What {
    /// Corners + Lucas-Kanade timing per frame pair.
    Flow(super::flow::BenchArgs),
    /// Evaluation speed (HOTA + CLEAR + Identity) over a results folder.
    Eval(super::eval::BenchArgs),
    /// Detector stage timings (decode, preprocess, inference, postprocess).
    Detect(super::detect::BenchArgs),
    /// Real-time latency of the look-back modes against detecting every frame, side by side.
    Lookback(super::lookback::BenchArgs),
    /// Tracker speed (frames/s, microseconds per object) on a crowd of a chosen density or a detection file.
    Track(TrackArgs),
    /// Many independent streams (cameras) paced at 30 fps on a thread pool: p99 latency per frame, for a
    /// tracker or the look-back frame loop.
    Streams(StreamsArgs),
    /// The look-back frame loop's cost per frame and per object against the number of objects in view,
    /// on rendered scenes.
    LookbackDensity(LookbackDensityArgs),
    /// Memory over a long synthetic run: a tracker on a seeded crowd, or a look-back mode on a rendered
    /// scene (virtual clock), resident memory sampled at the start, after the warm-up and at the end.
    Soak(SoakArgs),
    /// Association frames/s of a tracker over a detection file or a split (DeepSORT's `.npy` features, or
    /// synthetic ones for the appearance trackers).
    Association(AssociationArgs),
}

/// Flags of `kestrel bench soak`.
#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// sort, bytetrack, ocsort, centertrack, or a look-back mode (lookback, lookback-plus, ...).
    #[arg(long, value_parser = soak_subject)]
    pub tracker: kestrel::soak::Subject,
    /// Frames to run (a look-back scene has at most 999999; longer runs repeat one with --scene-period).
    #[arg(long, default_value_t = 100_000, value_parser = crate::cli::at_least_one)]
    pub frames: usize,
    /// Seed of the crowd or the scene.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trackers: the crowd's places (objects walking at once at most).
    #[arg(long, default_value_t = 40, value_parser = crate::cli::at_least_one)]
    pub population: usize,
    /// Look-back modes: the skip.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=kestrel::lookback::MAX_SKIP as i64))]
    pub skip: u32,
    /// Look-back modes: repeat the scene every N frames (the same frames and detector boxes each time),
    /// so that buffers reach their sizes in the first repeats and later growth is a leak.
    #[arg(long, value_name = "N")]
    pub scene_period: Option<usize>,
    /// Write {"frames", "seconds", "rss_start_kb", "rss_after_warmup_kb", "rss_end_kb", "rss_peak_kb", ...}
    /// here.
    #[arg(long, value_name = "FILE")]
    pub json: Option<std::path::PathBuf>,
}

fn soak_subject(s: &str) -> Result<kestrel::soak::Subject, String> {
    s.parse().map_err(|e: kestrel::Error| e.to_string())
}

/// Runs `kestrel bench soak`: prints the figures and the growth after the warm-up in bytes per frame.
fn run_soak(a: SoakArgs) -> anyhow::Result<()> {
    use kestrel::soak::{SoakConfig, run_soak};
    super::check_outputs(&[a.json.as_deref()])?;
    let mut cfg = SoakConfig::new(a.tracker, a.frames);
    cfg.seed = a.seed;
    cfg.population = a.population;
    cfg.skip = a.skip;
    cfg.scene_period = a.scene_period;
    let r = run_soak(&cfg, &mut |_| {})?;
    let growth = r.growth_bytes_per_frame();
    println!(
        "kestrel bench soak: {} over {} frames in {:.1} s ({:.0} frames/s); {} objects appeared, largest \
         id {}, at most {} tracks in a frame",
        r.subject,
        r.frames,
        r.seconds,
        r.frames as f64 / r.seconds.max(1e-9),
        r.objects,
        r.largest_id,
        r.most_tracks
    );
    println!(
        "RSS KiB: start {}, after warm-up ({} frames) {}, end {}, peak {}; growth after warm-up {growth:.3} \
         bytes/frame",
        r.rss_start_kb, r.warmup_frames, r.rss_after_warmup_kb, r.rss_end_kb, r.rss_peak_kb
    );
    let samples: Vec<String> = r
        .rss_samples_kb
        .iter()
        .map(|s| format!("{}@{}", s.1, s.0))
        .collect();
    println!("RSS KiB at frames (KiB@frames): {}", samples.join(" "));
    if let Some(p) = &a.json {
        let mut doc = serde_json::to_value(&r)?;
        doc["growth_bytes_per_frame"] = serde_json::json!(growth);
        super::write_json(p, &doc)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Flags of `kestrel bench association`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("input").args(["dets", "mot_dir"]).required(true)))]
pub struct AssociationArgs {
    /// The tracker to time.
    #[arg(long)]
    tracker: kestrel::trackers::TrackerKind,
    /// One detection file (MOTChallenge text, or DeepSORT's `.npy` with features).
    #[arg(long, value_name = "FILE")]
    dets: Option<PathBuf>,
    /// Its seqinfo.ini (frame rate, last frame).
    #[arg(long, value_name = "FILE", requires = "dets")]
    seqinfo: Option<PathBuf>,
    /// A MOTChallenge split folder: every <SEQ>/det/<det-name>.
    #[arg(long, value_name = "DIR")]
    mot_dir: Option<PathBuf>,
    /// Detection file name inside each <SEQ>/det/ for --mot-dir.
    #[arg(long, value_name = "NAME", default_value = "det.txt")]
    det_name: String,
    /// Attach a deterministic random unit vector to every detection, from one SplitMix64 generator
    /// seeded with SEED (replacing any features of the input).
    #[arg(long, value_name = "SEED")]
    synthetic_embeddings: Option<u64>,
    /// Width of the synthetic vectors; with features from the input, the width they must have.
    #[arg(long, value_name = "D", value_parser = crate::cli::at_least_one)]
    embeddings_dim: Option<usize>,
    /// Set a tracker parameter (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Timed passes (fresh trackers each); the fastest and the median are reported.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = crate::cli::at_least_one)]
    repeat: usize,
}

/// Runs `kestrel bench association`.
fn run_association(a: AssociationArgs) -> anyhow::Result<()> {
    use anyhow::bail;
    use kestrel::io::mot::DetOptions;
    use kestrel::trackers::bench::{bench_track, with_synthetic_embeddings};
    use kestrel::trackers::{Sequence, TrackerSetup, read_split_sequences};
    let setup = TrackerSetup {
        set: a.set.clone(),
        ..TrackerSetup::new(a.tracker)
    };
    setup.config(None)?;
    let opts = DetOptions::default();
    let mut seqs = match (&a.dets, &a.mot_dir) {
        (Some(d), _) => vec![Sequence::read(d, a.seqinfo.as_deref(), &opts)?],
        (None, Some(root)) => read_split_sequences(root, &a.det_name, &opts)?,
        (None, None) => bail!("give --dets FILE or --mot-dir DIR"),
    };
    let dim = a.embeddings_dim;
    for s in &mut seqs {
        if let Some(seed) = a.synthetic_embeddings {
            s.dets = with_synthetic_embeddings(&s.dets, dim.unwrap_or(512), seed)?;
        } else if let Some(want) = dim {
            let found = s
                .dets
                .iter()
                .flat_map(|(_, d)| d)
                .find_map(|d| d.embedding.as_ref());
            match found {
                Some(e) if e.len() == want => {}
                Some(e) => bail!(
                    "{}: features of width {}, --embeddings-dim {want}",
                    s.name,
                    e.len()
                ),
                None => bail!(
                    "{}: no features to check --embeddings-dim against (add --synthetic-embeddings SEED)",
                    s.name
                ),
            }
        }
        if a.tracker.needs_embeddings()
            && s.dets
                .iter()
                .flat_map(|(_, d)| d)
                .any(|d| d.embedding.is_none())
        {
            bail!(
                "{} compares appearance and {} has detections without features: give a .npy with \
                 features or --synthetic-embeddings SEED",
                a.tracker.name(),
                s.name
            );
        }
    }
    let b = bench_track(&seqs, a.repeat, &|s: &Sequence| setup.config(s.frame_rate))?;
    let feats = match (a.synthetic_embeddings, dim) {
        (Some(seed), d) => format!("synthetic {}-d features, seed {seed}", d.unwrap_or(512)),
        (None, _) => "the input's features, if any".to_string(),
    };
    println!(
        "{}: {} sequence(s), {} frames per pass, {feats}; association {:.0} frames/s (best of {}), {:.0} \
         frames/s (median)",
        a.tracker.name(),
        seqs.len(),
        b.frames,
        b.best_fps(),
        b.seconds.len(),
        b.median_fps()
    );
    Ok(())
}

/// Runs the chosen benchmark.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        What::Flow(a) => super::flow::run_bench(a),
        What::Eval(a) => super::eval::run_bench(a),
        What::Detect(a) => super::detect::run_bench(a),
        What::Lookback(a) => super::lookback::run_bench(a),
        What::Track(a) => run_track(a),
        What::Streams(a) => run_streams(a),
        What::LookbackDensity(a) => run_lookback_density(a),
        What::Soak(a) => run_soak(a),
        What::Association(a) => run_association(a),
    }
}

/// Where the detections come from.
#[derive(Debug, clap::Args)]
struct CrowdArgs {
    /// People per frame: a seeded synthetic crowd (1920 x 1080), or with --mot20-gt the N smallest visible
    /// pedestrian identities of each frame of that ground truth.
    #[arg(long, value_parser = crate::cli::at_least_one)]
    density: Option<usize>,
    /// MOT20 ground truth (e.g. ../shared/data/MOT20/train/MOT20-01/gt/gt.txt) made into detections.
    #[arg(long, value_name = "GT", requires = "density")]
    mot20_gt: Option<PathBuf>,
    /// A MOTChallenge detection file instead of a crowd.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["density", "mot20_gt"])]
    dets: Option<PathBuf>,
    /// Frames of the synthetic crowd.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u32).range(1..))]
    frames: u32,
    /// Seed of the synthetic crowd.
    #[arg(long, default_value_t = 20)]
    seed: u64,
}

impl CrowdArgs {
    /// The detections and a name for them.
    fn load(&self) -> anyhow::Result<(FrameDets, String)> {
        Ok(match (&self.dets, self.density, &self.mot20_gt) {
            (Some(p), _, _) => (
                read_detections(p, &DetOptions::default())?,
                p.display().to_string(),
            ),
            (None, Some(n), Some(gt)) => (mot20_crowd(gt, n)?, format!("mot20:{n}")),
            (None, Some(n), None) => (
                synthetic_crowd(&CrowdParams {
                    density: n,
                    frames: self.frames,
                    seed: self.seed,
                    ..CrowdParams::default()
                }),
                format!("synthetic:{n}"),
            ),
            (None, None, _) => {
                anyhow::bail!("give --density N (with or without --mot20-gt) or --dets FILE")
            }
        })
    }
}

/// `kestrel bench track`.
#[derive(Debug, clap::Args)]
pub struct TrackArgs {
    /// Tracker.
    #[arg(long, value_enum, default_value = "bytetrack")]
    tracker: TrackerKind,
    #[command(flatten)]
    crowd: CrowdArgs,
    /// Set a tracker parameter (repeatable); see `kestrel track --list-params`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Passes over the frames, each with a fresh tracker; the fastest is reported.
    #[arg(long, default_value_t = 5, value_parser = crate::cli::at_least_one)]
    passes: usize,
    /// Write the detections used as a MOTChallenge detection file (for a peer tracker).
    #[arg(long, value_name = "FILE")]
    write_dets: Option<PathBuf>,
    /// Write the figures as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

fn run_track(args: TrackArgs) -> anyhow::Result<()> {
    super::check_outputs(&[args.write_dets.as_deref(), args.json.as_deref()])?;
    if args.tracker.needs_embeddings() {
        anyhow::bail!(
            "--tracker {} needs appearance embeddings, which bench track does not make",
            args.tracker.name()
        );
    }
    let (dets, source) = args.crowd.load()?;
    if let Some(p) = &args.write_dets {
        let mut rows: Vec<MotRow> = Vec::with_capacity(dets.len());
        for (f, d) in dets.iter() {
            kestrel::io::mot::detections_to_rows(f, d, &mut rows);
        }
        kestrel::io::mot::write_detections(p, &rows, &WriteOptions::default())?;
    }
    let mut setup = TrackerSetup::new(args.tracker);
    setup.set = args.set.clone();
    let cfg = setup.config(None)?;
    let t: TrackTiming = time_tracker(&cfg, &dets, args.passes);
    let per_frame = t.detections as f64 / t.frames.max(1) as f64;
    println!(
        "{:<10} {source:<14} {:>5} frames {:>7.1} objects/frame  best {:>9.4} s (median {:.4})  {:>10.0} frames/s  {:>7.3} us/object",
        args.tracker.name(),
        t.frames,
        per_frame,
        t.best_seconds,
        t.median_seconds,
        t.fps(),
        t.us_per_object()
    );
    if let Some(p) = &args.json {
        super::write_json(
            p,
            &json!({
                "tracker": args.tracker.name(),
                "source": source,
                "frames": t.frames,
                "detections": t.detections,
                "objects_per_frame": per_frame,
                "reported_tracks": t.reported,
                "passes": args.passes,
                "best_seconds": t.best_seconds,
                "median_seconds": t.median_seconds,
                "frames_per_second": t.fps(),
                "us_per_object": t.us_per_object(),
            }),
        )?;
    }
    Ok(())
}

/// `kestrel bench streams`.
#[derive(Debug, clap::Args)]
pub struct StreamsArgs {
    /// Numbers of streams to run, comma-separated (e.g. 1,10,100).
    #[arg(long, value_delimiter = ',', default_value = "1", value_parser = crate::cli::at_least_one)]
    streams: Vec<usize>,
    /// After the given counts, keep doubling the last one until the p99 latency breaks one frame interval.
    #[arg(long)]
    until_break: bool,
    /// What every stream runs: sort, bytetrack, ocsort, centertrack (on seeded synthetic crowds), or a
    /// look-back mode such as lookback-plus (the frame loop on rendered scenes, see --skip and --size).
    #[arg(long, default_value = "bytetrack", value_parser = soak_subject)]
    tracker: kestrel::soak::Subject,
    /// Objects per frame in every stream [default: 20 for a tracker, 10 for a look-back mode]. Trackers:
    /// one synthetic crowd per stream up to 16, then reused; look-back: 4 rendered scenes, reused.
    #[arg(long, value_parser = crate::cli::at_least_one)]
    objects: Option<usize>,
    /// Look-back modes: the detector looks at every (skip + 1)-th frame and answers skip + 1 frames later
    /// (stream i's key frames shifted by i frames, as one detector serving the cameras in turn).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=63))]
    skip: u32,
    /// Look-back modes: the frame size, WxH.
    #[arg(long, default_value = "640x480", value_name = "WxH", value_parser = super::detect::parse_size)]
    size: (u32, u32),
    /// Threads of the pool.
    #[arg(long, default_value_t = 1, value_parser = crate::cli::at_least_one)]
    threads: usize,
    /// Frames per stream.
    #[arg(long, default_value_t = 150, value_parser = crate::cli::at_least_one)]
    frames: usize,
    /// Arrival rate of each stream's frames.
    #[arg(long, default_value_t = 30.0, value_parser = crate::cli::finite)]
    fps: f64,
    /// Write the curve as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Plot p99 latency against streams here (.svg or .png).
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
}

/// Distinct seeded crowds behind the tracker streams: enough that neighbouring streams differ, few enough
/// that a thousand streams do not hold a thousand copies.
const DISTINCT_CROWDS: usize = 16;

/// Distinct rendered scenes behind the look-back streams (each is `frames` grey images in memory).
const DISTINCT_SCENES: usize = 4;

/// What the streams of one run are fed.
enum StreamInput {
    Crowds(kestrel::trackers::TrackerConfig, Vec<FrameDets>),
    Scenes(kestrel::lookback::Mode, Vec<kestrel::bench::LookbackScene>),
}

impl StreamInput {
    /// A paced run of `n` streams.
    fn run(&self, n: usize, a: &StreamsArgs) -> anyhow::Result<PacedRun> {
        Ok(match self {
            StreamInput::Crowds(cfg, crowds) => {
                let mut pool = StreamPool::trackers(cfg, n, a.threads)?;
                run_paced(&mut pool, a.frames, a.fps, |i, f, s| {
                    s.update(crowds[i % crowds.len()].get(f as u32 + 1))
                })
            }
            StreamInput::Scenes(mode, scenes) => {
                // Key frames staggered over the streams, as one detector serving the cameras in turn
                // would hand them out (with all in step, every answer would land at the same frame).
                let streams = (0..n)
                    .map(|i| {
                        LookbackStream::new(
                            *mode,
                            kestrel::lookback::LookbackParams::default(),
                            a.fps,
                            a.skip as usize,
                        )
                        .map(|s| s.with_phase(i))
                    })
                    .collect::<kestrel::Result<Vec<_>>>()?;
                let mut pool = StreamPool::new(streams, a.threads)?;
                let failed = std::sync::Mutex::new(None);
                let run = run_paced(&mut pool, a.frames, a.fps, |i, f, s| {
                    let scene = &scenes[i % scenes.len()];
                    if let Err(e) = s.step(&scene.frames[f], |j| &scene.detections[j]) {
                        *failed.lock().expect("not poisoned") = Some(e);
                    }
                });
                if let Some(e) = failed.into_inner().expect("not poisoned") {
                    return Err(e.into());
                }
                run
            }
        })
    }
}

fn run_streams(args: StreamsArgs) -> anyhow::Result<()> {
    use kestrel::soak::Subject;
    super::check_outputs(&[args.json.as_deref(), args.plot.as_deref()])?;
    if args.fps.is_nan() || args.fps <= 0.0 {
        anyhow::bail!("--fps must be positive, found {}", args.fps);
    }
    let (input, objects, what) = match args.tracker {
        Subject::Tracker(kind) => {
            let objects = args.objects.unwrap_or(20);
            let cfg = TrackerSetup::new(kind).config(Some(args.fps))?;
            let crowds: Vec<FrameDets> = (0..DISTINCT_CROWDS)
                .map(|i| {
                    synthetic_crowd(&CrowdParams {
                        density: objects,
                        frames: args.frames as u32,
                        seed: 1000 + i as u64,
                        ..CrowdParams::default()
                    })
                })
                .collect();
            let what = format!("{} on synthetic crowds", kind.name());
            (StreamInput::Crowds(cfg, crowds), objects, what)
        }
        Subject::Lookback(mode) => {
            let objects = args.objects.unwrap_or(10);
            let frames = u32::try_from(args.frames)
                .ok()
                .filter(|&f| f <= 100_000)
                .ok_or_else(|| {
                    anyhow::anyhow!("--frames: a look-back run renders at most 100000")
                })?;
            let bar =
                super::progress::bar("rendering", Some(DISTINCT_SCENES as u64), "scenes", true);
            let scenes = (0..DISTINCT_SCENES)
                .map(|i| {
                    let s = lookback_scene(objects, frames, args.size, 2000 + i as u64);
                    bar.inc(1);
                    s
                })
                .collect::<kestrel::Result<Vec<_>>>()?;
            bar.finish_and_clear();
            let what = format!(
                "{} frame loop on {}x{} scenes, skip {}",
                mode.name(),
                args.size.0,
                args.size.1,
                args.skip
            );
            (StreamInput::Scenes(mode, scenes), objects, what)
        }
    };
    let budget_ms = 1000.0 / args.fps;
    println!(
        "streams of {what}, {objects} objects/frame, at {} fps on {} thread(s); budget {budget_ms:.1} ms per \
         frame",
        args.fps, args.threads
    );
    println!(
        "{:>8} {:>10} {:>10} {:>10}  keeps up",
        "streams", "p50 ms", "p99 ms", "max ms"
    );
    let mut runs: Vec<PacedRun> = Vec::new();
    let mut counts = args.streams.clone();
    let mut k = 0;
    while k < counts.len() {
        let n = counts[k];
        let run = input.run(n, &args)?;
        println!(
            "{n:>8} {:>10.3} {:>10.3} {:>10.3}  {}",
            1e3 * run.quantile(0.5),
            1e3 * run.quantile(0.99),
            1e3 * run.quantile(1.0),
            if run.keeps_up() { "yes" } else { "no" }
        );
        let broke = !run.keeps_up();
        runs.push(run);
        if args.until_break && !broke && k + 1 == counts.len() {
            counts.push(n * 2);
        }
        k += 1;
    }
    let best = runs
        .iter()
        .filter(|r| r.keeps_up())
        .map(|r| r.streams)
        .max();
    match best {
        Some(n) => println!(
            "sustained: {n} streams with p99 < {budget_ms:.1} ms = {:.1} streams per core",
            n as f64 / args.threads as f64
        ),
        None => println!("no stream count kept p99 under {budget_ms:.1} ms"),
    }
    if let Some(p) = &args.plot {
        let p99: Vec<(f64, f64)> = runs
            .iter()
            .map(|r| (r.streams as f64, 1e3 * r.quantile(0.99)))
            .collect();
        let budget = runs.iter().map(|r| (r.streams as f64, budget_ms)).collect();
        let plot = Plot::Line(LinePlot {
            title: format!(
                "{what}, {objects} objects/frame, {} thread(s)",
                args.threads
            ),
            x_label: "streams".into(),
            y_label: "p99 latency per frame (ms)".into(),
            series: vec![
                Series {
                    name: "p99".into(),
                    points: p99,
                },
                Series {
                    name: format!("{budget_ms:.1} ms budget"),
                    points: budget,
                },
            ],
            y_range: None,
        });
        plot.write(p, 800, 500)?;
    }
    if let Some(p) = &args.json {
        let rows: Vec<_> = runs
            .iter()
            .map(|r| {
                json!({
                    "streams": r.streams,
                    "p50_ms": 1e3 * r.quantile(0.5),
                    "p99_ms": 1e3 * r.quantile(0.99),
                    "max_ms": 1e3 * r.quantile(1.0),
                    "keeps_up": r.keeps_up(),
                })
            })
            .collect();
        let lookback = matches!(args.tracker, Subject::Lookback(_));
        super::write_json(
            p,
            &json!({
                "tracker": args.tracker.name(),
                "objects": objects,
                "skip": lookback.then_some(args.skip),
                "size": lookback.then(|| format!("{}x{}", args.size.0, args.size.1)),
                "threads": args.threads,
                "fps": args.fps,
                "frames": args.frames,
                "runs": rows,
                "sustained_streams": best,
                "streams_per_core": best.map(|n| n as f64 / args.threads as f64),
            }),
        )?;
    }
    Ok(())
}

/// `kestrel bench lookback-density`.
#[derive(Debug, clap::Args)]
pub struct LookbackDensityArgs {
    /// The look-back mode.
    #[arg(long, default_value = "lookback-plus")]
    mode: kestrel::lookback::Mode,
    /// Objects in view, comma-separated: one rendered scene each.
    #[arg(long, value_delimiter = ',', default_value = "1,2,5,10,20,50,100", value_parser = crate::cli::at_least_one)]
    objects: Vec<usize>,
    /// The detector looks at every (skip + 1)-th frame and answers skip + 1 frames later.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=63))]
    skip: u32,
    /// Frame size, WxH.
    #[arg(long, default_value = "640x480", value_name = "WxH", value_parser = super::detect::parse_size)]
    size: (u32, u32),
    /// Frames per scene.
    #[arg(long, default_value_t = 150, value_parser = clap::value_parser!(u32).range(2..=100_000))]
    frames: u32,
    /// Passes over each scene, each with a fresh loop; the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = crate::cli::at_least_one)]
    passes: usize,
    /// Seed of the scenes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the figures as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Plot microseconds per frame and per object against objects here (.svg or .png).
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
}

/// One scene's figures.
struct LoopTiming {
    objects: usize,
    tracks_per_frame: f64,
    us_per_frame: f64,
    p99_us: f64,
}

fn run_lookback_density(a: LookbackDensityArgs) -> anyhow::Result<()> {
    super::check_outputs(&[a.json.as_deref(), a.plot.as_deref()])?;
    println!(
        "{} frame loop, {}x{}, skip {}, {} frames, one thread: the fastest of {} passes",
        a.mode.name(),
        a.size.0,
        a.size.1,
        a.skip,
        a.frames,
        a.passes
    );
    println!(
        "{:>8} {:>12} {:>12} {:>12} {:>12}",
        "objects", "tracks/frame", "us/frame", "p99 us", "us/object"
    );
    let mut rows = Vec::new();
    for &n in &a.objects {
        let scene = lookback_scene(n, a.frames, a.size, a.seed)?;
        let mut best: Option<LoopTiming> = None;
        for _ in 0..a.passes {
            let mut s = LookbackStream::new(
                a.mode,
                kestrel::lookback::LookbackParams::default(),
                30.0,
                a.skip as usize,
            )?;
            let mut times = Vec::with_capacity(scene.frames.len());
            let mut tracks = 0usize;
            for f in &scene.frames {
                let t = std::time::Instant::now();
                s.step(f, |j| &scene.detections[j])?;
                times.push(t.elapsed().as_secs_f64() * 1e6);
                tracks += s.output().len();
            }
            let mean = times.iter().sum::<f64>() / times.len() as f64;
            times.sort_by(f64::total_cmp);
            let k = ((0.99 * times.len() as f64).ceil() as usize).clamp(1, times.len());
            let t = LoopTiming {
                objects: n,
                tracks_per_frame: tracks as f64 / times.len() as f64,
                us_per_frame: mean,
                p99_us: times[k - 1],
            };
            if best
                .as_ref()
                .is_none_or(|b| t.us_per_frame < b.us_per_frame)
            {
                best = Some(t);
            }
        }
        let t = best.expect("at least one pass");
        println!(
            "{:>8} {:>12.1} {:>12.1} {:>12.1} {:>12.2}",
            t.objects,
            t.tracks_per_frame,
            t.us_per_frame,
            t.p99_us,
            t.us_per_frame / t.tracks_per_frame.max(1.0)
        );
        rows.push(t);
    }
    if let Some(p) = &a.plot {
        let per_object = rows
            .iter()
            .map(|t| {
                (
                    t.objects as f64,
                    t.us_per_frame / t.tracks_per_frame.max(1.0),
                )
            })
            .collect();
        let plot = Plot::Line(LinePlot {
            title: format!(
                "{} frame loop, {}x{}, skip {}: cost per tracked object",
                a.mode.name(),
                a.size.0,
                a.size.1,
                a.skip
            ),
            x_label: "objects in view".into(),
            y_label: "microseconds per object per frame".into(),
            series: vec![Series {
                name: "us/object".into(),
                points: per_object,
            }],
            y_range: None,
        });
        plot.write(p, 800, 500)?;
    }
    if let Some(p) = &a.json {
        let doc: Vec<_> = rows
            .iter()
            .map(|t| {
                json!({
                    "objects": t.objects,
                    "tracks_per_frame": t.tracks_per_frame,
                    "us_per_frame": t.us_per_frame,
                    "p99_us_per_frame": t.p99_us,
                    "us_per_object": t.us_per_frame / t.tracks_per_frame.max(1.0),
                })
            })
            .collect();
        super::write_json(
            p,
            &json!({
                "mode": a.mode.name(),
                "skip": a.skip,
                "size": format!("{}x{}", a.size.0, a.size.1),
                "frames": a.frames,
                "passes": a.passes,
                "rows": doc,
            }),
        )?;
    }
    Ok(())
}
