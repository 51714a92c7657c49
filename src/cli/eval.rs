//! `kestrel eval` (MOTChallenge / KITTI with TrackEval's numbers, `otb`, `det`) and `kestrel bench eval`:
//! flags into [`SplitConfig`] and the other families' inputs, the library's evaluation, tables and JSON.

use super::{progress, write_json};
use anyhow::{Context, bail};
use clap::Subcommand;
use kestrel::eval::det::{
    DetCounts, DetEvalOptions, evaluate_detections, mot_ground_truth, mot_predictions,
};
use kestrel::eval::kitti::KittiClass;
use kestrel::eval::otb::{evaluate_otb, read_otb_result};
use kestrel::eval::{
    Benchmark, MetricSet, MotMetrics, SequenceList, SplitConfig, SplitResults, SplitRules,
    evaluate_split, evaluate_split_with_progress,
};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Flags of `kestrel eval`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    what: Option<What>,
    // Boxed: the CLI's enum of subcommands stays small.
    #[command(flatten)]
    mot: Box<MotArgs>,
}

#[derive(Debug, Subcommand)]
enum What {
    /// Single-object OTB metrics: IoU TP rate, NCD TP rate, mean IoU, success AUC, precision at 20 px.
    Otb(OtbArgs),
    /// Detection metrics: TP, FP, FN, precision, recall, F1, mean IoU, AP@0.5, COCO AP@[.5:.95].
    Det(DetArgs),
}

/// Flags of the MOTChallenge / KITTI evaluation.
#[derive(Debug, Clone, clap::Args)]
pub struct MotArgs {
    /// Benchmark rules: MOT15 (no preprocessing), MOT16, MOT17, MOT20 (distractor removal) or KITTI.
    #[arg(long, value_name = "NAME")]
    benchmark: Option<String>,
    /// Ground truth: a MOTChallenge split folder (<SEQ>/gt/gt.txt, <SEQ>/seqinfo.ini) or, for KITTI, the
    /// folder holding label_02/<SEQ>.txt.
    #[arg(long, value_name = "DIR")]
    gt: Option<PathBuf>,
    /// Tracker results: a folder of <SEQ>.txt files.
    #[arg(long, value_name = "DIR")]
    results: Option<PathBuf>,
    /// Sequences to evaluate from a seqmap (TrackEval's: header `name`, one sequence per line; KITTI:
    /// `<seq> empty <first> <frames>`, required for KITTI).
    #[arg(long, value_name = "FILE")]
    seqmap: Option<PathBuf>,
    /// Sequences to evaluate, comma-separated (default: every sequence folder of --gt, or with
    /// --from-results every <SEQ>.txt in --results).
    #[arg(long, value_name = "A,B,...", value_delimiter = ',')]
    seqs: Vec<String>,
    /// Evaluate the sequences named by the .txt files in --results instead of those of --gt.
    #[arg(long)]
    from_results: bool,
    /// Metric families, comma-separated (Count is always computed).
    #[arg(long, value_name = "LIST", default_value = "hota,clear,identity,count")]
    metrics: String,
    /// KITTI classes to evaluate, comma-separated.
    #[arg(long, value_name = "LIST", default_value = "car,pedestrian")]
    classes: String,
    /// Write every value at full precision (TrackEval's field names, fractions) to this JSON file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Worker threads (0 = all cores).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = crate::cli::threads)]
    threads: usize,
    /// Only print the COMBINED rows.
    #[arg(long)]
    quiet: bool,
    /// Draw HOTA, MOTA and IDF1 per sequence and COMBINED as a bar chart (PNG, or SVG by extension).
    #[arg(long, value_name = "FILE", value_parser = crate::cli::plot_path)]
    plot: Option<PathBuf>,
    /// Print TrackEval's own tables (every field of each metric family, as its console output; wider
    /// than a terminal) instead of the summary table.
    #[arg(long)]
    trackeval_table: bool,
    /// Read a ground-truth file once per sequence even when several sequences share it (as TrackEval
    /// does; for like-for-like timings).
    #[arg(long)]
    reread_gt: bool,
}

/// Flags of `kestrel eval otb`.
#[derive(Debug, clap::Args)]
struct OtbArgs {
    /// Ground truth `groundtruth_rect.txt` (x,y,w,h per line).
    #[arg(long, value_name = "FILE")]
    gt: PathBuf,
    /// Tracker result: one x,y,w,h per frame (OTB format), or MOTChallenge rows (several boxes per frame are
    /// reduced to the one with the highest IoU with the ground truth; frames without rows have no box).
    #[arg(long, value_name = "FILE")]
    result: PathBuf,
    /// NCD threshold for the NCD TP rate.
    #[arg(long, value_name = "X", default_value_t = 0.5, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    ncd_threshold: f64,
    /// Write the metrics as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// Flags of `kestrel eval det`.
#[derive(Debug, clap::Args)]
struct DetArgs {
    /// Ground truth: MOTChallenge gt rows (rows with flag 0 are dropped; with --gt-class only that class).
    #[arg(long, value_name = "FILE")]
    gt: PathBuf,
    /// Detections: MOTChallenge rows (frame, -1, box, score[, class]).
    #[arg(long, value_name = "FILE")]
    dets: PathBuf,
    /// Keep only ground truth of this class (column 8), e.g. 1 for MOT pedestrians; -1 keeps every row.
    #[arg(
        long,
        value_name = "C",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    gt_class: i32,
    /// Evaluate per class using column 8 of both files (default: one class, every detection a candidate).
    #[arg(long)]
    per_class: bool,
    /// Score threshold of the TP / FP / FN counts.
    #[arg(long, value_name = "S", default_value_t = 0.25, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    score_threshold: f64,
    /// IoU threshold of a TP (counts and AP@0.5).
    #[arg(long, value_name = "IOU", default_value_t = 0.5, value_parser = crate::cli::fraction, allow_negative_numbers = true)]
    iou_threshold: f64,
    /// Write the metrics as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// Runs `kestrel eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        Some(What::Otb(a)) => run_otb(a),
        Some(What::Det(a)) => run_det(a),
        None => {
            let a = args.mot;
            super::check_outputs(&[a.json.as_deref(), a.plot.as_deref()])?;
            let cfg = a.config()?;
            let bar = progress::bar("evaluating", None, "sequences", true);
            let res = evaluate_split_with_progress(&cfg, &|n| {
                bar.set_length(n as u64);
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            eprint!("{}", kestrel::eval::CoverageGap::warning(&res.gaps));
            if let Some(path) = &a.json {
                write_json(path, &res.to_json())?;
            }
            if let Some(path) = &a.plot {
                plot_results(path, &res)?;
            }
            if a.trackeval_table {
                print!("{}", res.table(!a.quiet));
            } else {
                print!("{}", summary_table(&res, !a.quiet));
            }
            Ok(())
        }
    }
}

impl MotArgs {
    /// The library's split configuration these flags describe.
    fn config(&self) -> anyhow::Result<SplitConfig> {
        let bench = self
            .benchmark
            .as_deref()
            .context("--benchmark is required (MOT15, MOT16, MOT17, MOT20, KITTI)")?;
        let gt = self.gt.clone().context("--gt DIR is required")?;
        if !bench.eq_ignore_ascii_case("KITTI") {
            let seq = gt.file_name().map(|n| n.to_string_lossy().into_owned());
            let one = format!(
                " with --seqs {} to score this sequence alone",
                seq.unwrap_or_default()
            );
            if let Some(problem) = super::split_folder_problem(&gt, &one) {
                bail!("--gt: {problem}");
            }
        }
        let results = self.results.clone().context("--results DIR is required")?;
        let kitti = bench.eq_ignore_ascii_case("KITTI");
        let rules = if kitti {
            SplitRules::Kitti {
                seqmap: self
                    .seqmap
                    .clone()
                    .context("KITTI needs --seqmap FILE (e.g. evaluate_tracking.seqmap.val)")?,
                classes: KittiClass::parse_list(&self.classes).context("--classes")?,
            }
        } else {
            match Benchmark::parse(bench) {
                Some(b) => SplitRules::Mot(b),
                None => bail!(
                    "unknown --benchmark `{bench}`: expected MOT15, MOT16, MOT17, MOT20 or KITTI"
                ),
            }
        };
        let sequences = match (&self.seqmap, self.from_results) {
            _ if !self.seqs.is_empty() => SequenceList::Names(self.seqs.clone()),
            (Some(map), _) if !kitti => SequenceList::Seqmap(map.clone()),
            (_, true) => SequenceList::Results,
            _ => SequenceList::All,
        };
        Ok(SplitConfig {
            rules,
            gt,
            results,
            sequences,
            metrics: MetricSet::parse(&self.metrics)?,
            reread_gt: self.reread_gt,
            threads: self.threads,
        })
    }
}

/// Bar chart of HOTA / MOTA / IDF1 (percent) per sequence (by name) and COMBINED; for KITTI, of the first
/// class.
fn plot_results(path: &Path, res: &SplitResults) -> anyhow::Result<()> {
    use kestrel::viz::plot::{BarChart, Plot};
    let class = res.classes.first().context("no class evaluated")?;
    let mut rows: Vec<(&str, &MotMetrics)> = class
        .sequences
        .iter()
        .map(|(n, m)| (n.as_str(), m))
        .collect();
    rows.sort_by_key(|(n, _)| *n);
    rows.push(("COMBINED", &class.combined));
    let series = |f: fn(&MotMetrics) -> f64| rows.iter().map(|(_, m)| 100.0 * f(m)).collect();
    let chart = BarChart {
        title: "HOTA / MOTA / IDF1 per sequence".into(),
        y_label: "%".into(),
        categories: rows.iter().map(|(n, _)| n.to_string()).collect(),
        series: vec![
            ("HOTA".into(), series(MotMetrics::hota)),
            ("MOTA".into(), series(MotMetrics::mota)),
            ("IDF1".into(), series(MotMetrics::idf1)),
        ],
        y_range: None,
    };
    let plot = Plot::Bar(chart);
    let width = (160 + 90 * rows.len() as u32).clamp(640, 2400);
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"))
    {
        plot.write_svg(path, width, 480)?;
    } else {
        plot.write_png(path, width, 480)?;
    }
    Ok(())
}

fn run_otb(a: OtbArgs) -> anyhow::Result<()> {
    super::check_outputs(&[a.json.as_deref()])?;
    let gt = kestrel::io::otb::read_otb(&a.gt)?;
    let result = read_otb_result(&a.result, &gt)?;
    if let Some(note) = &result.note {
        eprintln!("note: {note} ({})", a.gt.display());
    }
    let m = evaluate_otb(&gt, &result.boxes, a.ncd_threshold);
    println!(
        "{:<12}{:<12}{:<12}{:<12}{:<14}{:<12}",
        "frames", "IoU TP %", "NCD TP %", "mean IoU %", "success AUC %", "prec@20 %"
    );
    println!(
        "{:<12}{:<12.3}{:<12.3}{:<12.3}{:<14.3}{:<12.3}",
        m.frames,
        100.0 * m.iou_tp,
        100.0 * m.ncd_tp,
        100.0 * m.mean_iou,
        100.0 * m.success_auc,
        100.0 * m.precision_20
    );
    if let Some(p) = &a.json {
        let mut v = serde_json::to_value(m)?;
        v["ncd_threshold"] = json!(a.ncd_threshold);
        write_json(p, &v)?;
    }
    Ok(())
}

fn run_det(a: DetArgs) -> anyhow::Result<()> {
    super::check_outputs(&[a.json.as_deref()])?;
    let gt_rows = kestrel::io::mot::read_rows(&a.gt)?;
    let det_rows = kestrel::io::mot::read_rows(&a.dets)?;
    let gt = mot_ground_truth(
        &gt_rows,
        (a.gt_class != -1).then_some(a.gt_class),
        a.per_class,
    );
    if gt.is_empty() && !gt_rows.is_empty() {
        let mut classes: Vec<i32> = gt_rows.iter().map(|r| r.class).collect();
        classes.sort_unstable();
        classes.dedup();
        let shown: Vec<String> = classes.iter().take(8).map(i32::to_string).collect();
        eprintln!(
            "note: {}: --gt-class {} (with the rows flagged 0 left out) kept none of the {} ground-truth \
             rows, whose classes are {}; every detection counts as a false positive (--gt-class -1 \
             keeps every class)",
            a.gt.display(),
            a.gt_class,
            gt_rows.len(),
            shown.join(", ")
        );
    }
    let preds = mot_predictions(&det_rows, a.per_class);
    let m = evaluate_detections(
        &gt,
        &preds,
        &DetEvalOptions {
            score_threshold: a.score_threshold,
            iou_threshold: a.iou_threshold,
        },
    );
    println!(
        "{:<8}{:<8}{:<8}{:<8}{:<8}{:<11}{:<9}{:<9}{:<11}{:<9}{:<13}",
        "class", "GT", "TP", "FP", "FN", "precision", "recall", "F1", "mean IoU", "AP50", "AP50:95"
    );
    let pct = |x: f64| format!("{:.3}", 100.0 * x);
    let row = |label: &str, gt: usize, c: &DetCounts, ap50: String, ap: String| {
        println!(
            "{:<8}{:<8}{:<8}{:<8}{:<8}{:<11}{:<9}{:<9}{:<11}{:<9}{:<13}",
            label,
            gt,
            c.tp,
            c.fp,
            c.fn_,
            pct(c.precision),
            pct(c.recall),
            pct(c.f1),
            pct(c.mean_iou),
            ap50,
            ap
        );
    };
    let opt = |v: Option<f64>| v.map_or("-".to_string(), pct);
    for c in &m.classes {
        row(
            &c.class.to_string(),
            c.gt,
            &c.counts,
            opt(c.ap50),
            opt(c.ap50_95),
        );
    }
    let total_gt: usize = m.classes.iter().map(|c| c.gt).sum();
    row("all", total_gt, &m.counts, pct(m.map50), pct(m.map50_95));
    if let Some(p) = &a.json {
        write_json(p, &serde_json::to_value(&m)?)?;
    }
    Ok(())
}

/// Flags of `kestrel bench eval`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    // Boxed: `kestrel bench`'s enum of benchmarks stays small.
    #[command(flatten)]
    mot: Box<MotArgs>,
    /// Timed repetitions of kestrel's evaluation (the minimum and median are reported).
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = crate::cli::at_least_one)]
    repeat: usize,
    /// Also time TrackEval on the same inputs with this Python (needs `trackeval` 1.3.0, numpy, scipy);
    /// defaults to $KESTREL_PYTHON when set.
    #[arg(long, value_name = "PYTHON")]
    trackeval: Option<PathBuf>,
    /// The TrackEval driver script.
    #[arg(long, value_name = "FILE", default_value = "scripts/trackeval_run.py")]
    trackeval_script: PathBuf,
    /// Skip TrackEval even if $KESTREL_PYTHON is set.
    #[arg(long)]
    no_trackeval: bool,
    /// Write the figures as JSON here.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs `kestrel bench eval`: times kestrel's evaluation (files read, preprocessing, the chosen metrics)
/// with 1 thread and with --threads, then TrackEval on the same inputs, and prints the ratio.
pub fn run_bench(args: BenchArgs) -> anyhow::Result<()> {
    let a = &args.mot;
    let repeat = args.repeat.max(1);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = if a.threads == 0 { cores } else { a.threads };
    // Timed in a pool built here, so that starting threads is not timed.
    let cfg = SplitConfig {
        threads: 0,
        ..a.config()?
    };
    let mut figures = serde_json::Map::new();
    let mut ours: Option<Value> = None;
    for t in if threads > 1 {
        vec![1, threads]
    } else {
        vec![1]
    } {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
        let mut times = Vec::with_capacity(repeat);
        let mut cpu = Vec::with_capacity(repeat);
        for _ in 0..repeat {
            let c0 = process_cpu_seconds();
            let t0 = Instant::now();
            let out = pool.install(|| evaluate_split(&cfg))?;
            times.push(t0.elapsed().as_secs_f64());
            if let (Some(c0), Some(c1)) = (c0, process_cpu_seconds()) {
                cpu.push(c1 - c0);
            }
            ours = Some(out.to_json());
        }
        let min = times.iter().copied().fold(f64::INFINITY, f64::min);
        let med = median(&mut times);
        print!(
            "kestrel eval, {t} thread(s): wall min {min:.4} s, median {med:.4} s over {repeat} runs"
        );
        figures.insert(format!("kestrel_{t}_threads_min_s"), json!(min));
        figures.insert(format!("kestrel_{t}_threads_median_s"), json!(med));
        if !cpu.is_empty() {
            let c = median(&mut cpu);
            print!("; CPU median {c:.4} s");
            figures.insert(format!("kestrel_{t}_threads_cpu_median_s"), json!(c));
        }
        println!();
    }
    let python = if args.no_trackeval {
        None
    } else {
        args.trackeval
            .clone()
            .or_else(|| std::env::var_os("KESTREL_PYTHON").map(PathBuf::from))
    };
    if let Some(py) = python {
        let bench = a.benchmark.as_deref().unwrap_or("MOT17");
        let kitti = bench.eq_ignore_ascii_case("KITTI");
        let tmp = std::env::temp_dir().join(format!(
            "kestrel_bench_trackeval_{}.json",
            std::process::id()
        ));
        let mut cmd = std::process::Command::new(&py);
        cmd.arg(&args.trackeval_script)
            .arg(if kitti { "kitti" } else { "mot" });
        cmd.arg("--gt").arg(a.gt.as_deref().context("--gt")?);
        cmd.arg("--results")
            .arg(a.results.as_deref().context("--results")?);
        cmd.arg("--json").arg(&tmp);
        cmd.arg("--metrics").arg(
            a.metrics
                .replace("count", "")
                .replace(",,", ",")
                .trim_matches(','),
        );
        if kitti {
            cmd.arg("--seqmap")
                .arg(a.seqmap.as_deref().context("--seqmap")?);
            cmd.arg("--classes").arg(&a.classes);
        } else {
            cmd.arg("--benchmark").arg(bench.to_ascii_uppercase());
            let seqs = match (&ours, a.seqs.is_empty()) {
                (Some(o), true) => o["sequences"]
                    .as_object()
                    .map(|m| m.keys().cloned().collect::<Vec<_>>().join(",")),
                _ => Some(a.seqs.join(",")),
            };
            if let Some(s) = seqs {
                cmd.arg("--seqs").arg(s);
            }
        }
        let t0 = Instant::now();
        let out = cmd
            .output()
            .with_context(|| format!("running {}", py.display()))?;
        let wall = t0.elapsed().as_secs_f64();
        if !out.status.success() {
            bail!(
                "TrackEval failed:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let stdout = String::from_utf8_lossy(&out.stdout);
        let elapsed: f64 = stdout
            .lines()
            .find_map(|l| l.strip_prefix("elapsed_s="))
            .context("TrackEval driver printed no elapsed_s")?
            .trim()
            .parse()?;
        let k1 = figures["kestrel_1_threads_min_s"]
            .as_f64()
            .unwrap_or(f64::NAN);
        let kn = figures
            .get(&format!("kestrel_{threads}_threads_min_s"))
            .and_then(Value::as_f64)
            .unwrap_or(k1);
        println!(
            "TrackEval 1.3.0: {elapsed:.4} s in evaluate() ({wall:.4} s with interpreter start-up)"
        );
        let te_cpu: Option<f64> = stdout
            .lines()
            .find_map(|l| l.strip_prefix("cpu_s="))
            .and_then(|v| v.trim().parse().ok());
        if let (Some(tc), Some(kc)) = (
            te_cpu,
            figures
                .get("kestrel_1_threads_cpu_median_s")
                .and_then(Value::as_f64),
        ) {
            println!(
                "CPU time: TrackEval {tc:.4} s, kestrel (1 thread) {kc:.4} s: {:.1}x",
                tc / kc
            );
            figures.insert("trackeval_cpu_s".into(), json!(tc));
            figures.insert("speedup_cpu_1_thread".into(), json!(tc / kc));
        }
        println!(
            "speed-up: {:.1}x with 1 thread, {:.1}x with {threads} threads (TrackEval's evaluate() / kestrel's min)",
            elapsed / k1,
            elapsed / kn
        );
        figures.insert("trackeval_evaluate_s".into(), json!(elapsed));
        figures.insert("trackeval_process_s".into(), json!(wall));
        figures.insert("speedup_1_thread".into(), json!(elapsed / k1));
        figures.insert(format!("speedup_{threads}_threads"), json!(elapsed / kn));
        // The two evaluations must agree; say so with the figures.
        if let (Some(o), Ok(text)) = (&ours, std::fs::read_to_string(&tmp)) {
            let te: Value = serde_json::from_str(&text)?;
            let (n, worst) = max_diff(o, &te);
            println!("values compared with TrackEval: {n}, largest difference {worst:e}");
            figures.insert("values_compared".into(), json!(n));
            figures.insert("max_abs_diff".into(), json!(worst));
        }
        let _ = std::fs::remove_file(&tmp);
    } else {
        println!("TrackEval not timed (pass --trackeval PYTHON or set KESTREL_PYTHON)");
    }
    figures.insert("threads".into(), json!(threads));
    figures.insert("cores".into(), json!(cores));
    figures.insert("repeat".into(), json!(repeat));
    if let Some(p) = &args.out {
        write_json(p, &Value::Object(figures))?;
    }
    Ok(())
}

/// CPU time (user + system) of this process so far, from `/proc/self/stat` (Linux; `None` elsewhere).
/// Wall time on a busy machine measures the other processes too; CPU time does not.
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15 (1-based).
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on every mainstream Linux configuration.
    Some(ticks / 100.0)
}

/// Numbers present in both documents (matched by path) and their largest absolute difference.
fn max_diff(a: &Value, b: &Value) -> (usize, f64) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => x
            .iter()
            .filter_map(|(k, v)| y.get(k).map(|w| max_diff(v, w)))
            .fold((0, 0.0), |(n, m), (k, d)| (n + k, f64::max(m, d))),
        (Value::Array(x), Value::Array(y)) => x
            .iter()
            .zip(y)
            .map(|(v, w)| max_diff(v, w))
            .fold((0, 0.0), |(n, m), (k, d)| (n + k, f64::max(m, d))),
        (Value::Number(x), Value::Number(y)) => (
            1,
            (x.as_f64().unwrap_or(0.0) - y.as_f64().unwrap_or(0.0)).abs(),
        ),
        _ => (0, 0.0),
    }
}

/// The columns of the summary table, with what each means (printed under it).
const SUMMARY_COLUMNS: [(&str, &str); 10] = [
    (
        "HOTA",
        "higher is better: detection and association balanced (geometric mean of DetA and AssA)",
    ),
    (
        "DetA",
        "higher is better: detection accuracy (boxes found, at 19 IoU thresholds)",
    ),
    (
        "AssA",
        "higher is better: association accuracy (the same object keeping its id)",
    ),
    (
        "MOTA",
        "higher is better: 1 - (misses + false positives + id switches) / ground-truth boxes",
    ),
    (
        "IDF1",
        "higher is better: boxes matched with the right identity over the whole sequence",
    ),
    ("IDSW", "lower is better: identity switches"),
    (
        "FP",
        "lower is better: output boxes matching no ground truth (CLEAR, IoU 0.5)",
    ),
    (
        "FN",
        "lower is better: ground-truth boxes missed (CLEAR, IoU 0.5)",
    ),
    (
        "IDs",
        "tracker identities (compare with GT IDs: more means fragmented tracks)",
    ),
    ("GT IDs", "ground-truth identities"),
];

/// The summary table of a split's results: one row per sequence (with `per_sequence`) and COMBINED,
/// the ten columns of [`SUMMARY_COLUMNS`] (percentages with 2 decimals), a one-line summary and what each
/// column means; every line fits 120 columns for sequence names up to 30 characters (longer ones widen
/// the name column). `--trackeval-table` prints TrackEval's full tables instead.
fn summary_table(res: &kestrel::eval::SplitResults, per_sequence: bool) -> String {
    use std::fmt::Write as _;
    let pct = |v: f64| {
        if v.is_finite() {
            format!("{:.2}", 100.0 * v)
        } else {
            "-".to_string()
        }
    };
    let mean = |a: &[f64]| a.iter().sum::<f64>() / a.len() as f64;
    let cells = |m: &kestrel::eval::MotMetrics| -> Vec<String> {
        let (det_a, ass_a) = m
            .hota
            .as_ref()
            .map_or((f64::NAN, f64::NAN), |h| (mean(&h.det_a), mean(&h.ass_a)));
        let clear = |f: fn(&kestrel::eval::Clear) -> i64| {
            m.clear
                .as_ref()
                .map_or("-".to_string(), |c| f(c).to_string())
        };
        vec![
            pct(m.hota()),
            pct(det_a),
            pct(ass_a),
            pct(m.mota()),
            pct(m.idf1()),
            clear(|c| c.idsw),
            clear(|c| c.clr_fp),
            clear(|c| c.clr_fn),
            m.count.ids.to_string(),
            m.count.gt_ids.to_string(),
        ]
    };
    let mut out = String::new();
    for c in &res.classes {
        let mut rows: Vec<(String, Vec<String>)> = Vec::new();
        if per_sequence {
            let mut seqs: Vec<&(String, kestrel::eval::MotMetrics)> = c.sequences.iter().collect();
            seqs.sort_by(|a, b| a.0.cmp(&b.0));
            rows.extend(seqs.into_iter().map(|(n, m)| (n.clone(), cells(m))));
        }
        rows.push(("COMBINED".to_string(), cells(&c.combined)));
        let title = format!("{}-{}", res.tracker, c.name());
        let name_w = rows
            .iter()
            .map(|r| r.0.len())
            .max()
            .unwrap_or(0)
            .max(title.len());
        let widths: Vec<usize> = SUMMARY_COLUMNS
            .iter()
            .enumerate()
            .map(|(k, (h, _))| {
                rows.iter()
                    .map(|r| r.1[k].len())
                    .max()
                    .unwrap_or(0)
                    .max(h.len())
            })
            .collect();
        let _ = write!(out, "{title:<name_w$}");
        for ((h, _), w) in SUMMARY_COLUMNS.iter().zip(&widths) {
            let _ = write!(out, "  {h:>w$}");
        }
        out.push('\n');
        for (name, v) in &rows {
            let _ = write!(out, "{name:<name_w$}");
            for (x, w) in v.iter().zip(&widths) {
                let _ = write!(out, "  {x:>w$}");
            }
            out.push('\n');
        }
        let m = &c.combined;
        let _ = writeln!(
            out,
            "\n{} {}, {} sequence(s): HOTA {}, MOTA {}, IDF1 {}; {} ids ({} in the ground truth)",
            res.tracker,
            c.name(),
            c.sequences.len(),
            pct(m.hota()),
            pct(m.mota()),
            pct(m.idf1()),
            m.count.ids,
            m.count.gt_ids,
        );
    }
    out.push_str("\nColumns (%, TrackEval's definitions; --trackeval-table prints every field):\n");
    for (h, what) in SUMMARY_COLUMNS {
        let _ = writeln!(out, "  {h:<6}  {what}");
    }
    out
}
