//! `kestrel refine`: offline refinement of a folder of tracking results (`kestrel::refine`): short-track
//! removal, ByteTrack's linear interpolation, StrongSORT's Gaussian-smoothed interpolation; MOTChallenge
//! or KITTI files. With `--gt`, both folders are scored and the change printed.

use anyhow::{Context, bail};
use kestrel::eval::kitti::KittiClass;
use kestrel::eval::{Benchmark, MotMetrics, SequenceList, SplitConfig, SplitRules, evaluate_split};
use kestrel::io::kitti::{read_kitti, write_kitti_with};
use kestrel::io::mot::{WriteOptions, read_results, write_results_with};
use kestrel::refine::{Interpolation, RefineParams, refine_kitti, refine_mot};
use std::path::{Path, PathBuf};

/// Flags of `kestrel refine`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    kestrel refine --in results/ --out refined/ --interpolate 20\n  \
    kestrel refine --in strongsort/ --out strongsort_gsi/ --gsi\n  \
    kestrel refine --in bytetrack/ --out bytetrack_dti/ --interpolate 20 --gt MOT17/val_half --benchmark MOT17\n  \
    kestrel refine --in kitti_res/ --out kitti_dti/ --interpolate 10 --format kitti \\\n      \
    --gt KITTI/tracking/training --benchmark KITTI --seqmap evaluate_tracking.seqmap.val")]
pub struct Args {
    /// Folder of result files, one <SEQ>.txt per sequence.
    #[arg(long = "in", value_name = "DIR")]
    input: PathBuf,

    /// Output folder (created); one refined <SEQ>.txt per input file, written atomically.
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,

    /// Linear interpolation as ByteTrack's tools/interpolation.py: fill gaps whose ends are less than N
    /// frames apart (its n_dti; it runs 20), in tracks with more than --interp-min-rows rows.
    #[arg(long, value_name = "N", conflicts_with = "gsi")]
    interpolate: Option<u32>,

    /// Tracks need more rows than this to be interpolated (ByteTrack's n_min).
    #[arg(long, value_name = "N", default_value_t = 5)]
    interp_min_rows: usize,

    /// Gaussian-smoothed interpolation as StrongSORT's GSI.py: linear filling of gaps below
    /// --gsi-interval frames, then Gaussian-process smoothing of every box (--gsi-tau).
    #[arg(long)]
    gsi: bool,

    /// GSI's interval: gaps whose ends are less than this many frames apart are filled.
    #[arg(long, value_name = "N", default_value_t = 20)]
    gsi_interval: u32,

    /// GSI's tau (kernel length scale clip(tau * ln(tau^3 / n), 1 / tau, tau^2) for a track of n rows).
    #[arg(long, value_name = "TAU", default_value_t = 10.0, value_parser = positive)]
    gsi_tau: f64,

    /// Remove tracks with fewer than N rows (before interpolation).
    #[arg(long, value_name = "N", default_value_t = 0)]
    min_len: usize,

    /// File format: mot (frame,id,left,top,w,h,conf,...), kitti (17/18 space-separated columns), or auto
    /// (kitti when a file's first row has no comma).
    #[arg(long, value_enum, default_value_t = Format::Auto)]
    format: Format,

    /// Decimals of boxes and scores written.
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u8).range(0..=17))]
    decimals: u8,

    /// Ground truth to score the input and the output against: a MOTChallenge split folder
    /// (<SEQ>/gt/gt.txt, <SEQ>/seqinfo.ini) or, for KITTI, the folder holding label_02/.
    #[arg(long, value_name = "DIR", requires = "benchmark")]
    gt: Option<PathBuf>,

    /// Benchmark of --gt: MOT15, MOT16, MOT17, MOT20 or KITTI.
    #[arg(long, value_name = "NAME", requires = "gt")]
    benchmark: Option<String>,

    /// KITTI seqmap (frame counts) for --benchmark KITTI.
    #[arg(long, value_name = "FILE")]
    seqmap: Option<PathBuf>,
}

/// `--format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Format {
    Auto,
    Mot,
    Kitti,
}

fn positive(s: &str) -> Result<f64, String> {
    match super::finite(s)? {
        v if v > 0.0 => Ok(v),
        _ => Err(format!("expected a number > 0, found {s:?}")),
    }
}

/// Runs `kestrel refine`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let interpolation = match (a.interpolate, a.gsi) {
        (Some(n), false) => Interpolation::Linear {
            max_gap: n,
            min_rows: a.interp_min_rows,
        },
        (None, true) => Interpolation::Gsi {
            interval: a.gsi_interval,
            tau: a.gsi_tau,
        },
        (None, false) if a.min_len > 0 => Interpolation::None,
        (None, false) => bail!("nothing to do: give --interpolate N, --gsi or --min-len N"),
        (Some(_), true) => bail!("--interpolate and --gsi are exclusive (GSI interpolates itself)"),
    };
    let params = RefineParams {
        min_len: a.min_len,
        interpolation,
    };
    let benchmark = a.benchmark.as_deref().map(parse_benchmark).transpose()?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&a.input)
        .with_context(|| format!("{}: cannot list the folder", a.input.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "txt") && p.is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no <SEQ>.txt result files", a.input.display());
    }
    if a.input.canonicalize().ok() == a.out.canonicalize().ok() {
        bail!("--out must differ from --in (the inputs would be overwritten)");
    }
    kestrel::io::atomic::create_output_dir(&a.out)?;
    let opts = WriteOptions {
        decimals: Some(a.decimals as usize),
        conf_decimals: Some(a.decimals as usize),
    };
    let mut kitti_files = 0;
    let (mut rows_in, mut rows_out) = (0, 0);
    for f in &files {
        let out = a.out.join(f.file_name().expect("a file"));
        if is_kitti(f, a.format)? {
            kitti_files += 1;
            let rows = read_kitti(f)?;
            let refined = refine_kitti(&rows, &params);
            (rows_in, rows_out) = (rows_in + rows.len(), rows_out + refined.len());
            write_kitti_with(&out, &refined, &opts)?;
        } else {
            let rows = read_results(f)?;
            let refined = refine_mot(&rows, &params);
            (rows_in, rows_out) = (rows_in + rows.len(), rows_out + refined.len());
            write_results_with(&out, &refined, &opts)?;
        }
    }
    println!(
        "refined {} file(s) ({} KITTI): {rows_in} rows -> {rows_out} -> {}",
        files.len(),
        kitti_files,
        a.out.display()
    );
    if let (Some(gt), Some(b)) = (&a.gt, benchmark) {
        let names: Vec<String> = files
            .iter()
            .filter_map(|f| f.file_stem().map(|s| s.to_string_lossy().into_owned()))
            .collect();
        let before = score(gt, b, a.seqmap.as_deref(), &a.input, &names)?;
        let after = score(gt, b, a.seqmap.as_deref(), &a.out, &names)?;
        println!(
            "{:<12} {:>8} {:>8} {:>8} {:>6} {:>7}",
            "", "HOTA", "MOTA", "IDF1", "IDSW", "FN"
        );
        for ((class, m0), (_, m1)) in before.iter().zip(&after) {
            for (label, m) in [("before", m0), ("after", m1)] {
                println!("{}", summary_line(&format!("{class} {label}"), m));
            }
            println!(
                "{:<12} {:>+8.3} {:>+8.3} {:>+8.3}",
                format!("{class} change"),
                100.0 * (m1.hota() - m0.hota()),
                100.0 * (m1.mota() - m0.mota()),
                100.0 * (m1.idf1() - m0.idf1()),
            );
        }
    }
    Ok(())
}

/// A result row of the before / after table: HOTA, MOTA, IDF1 in percent, IDSW, FN.
fn summary_line(label: &str, m: &MotMetrics) -> String {
    let (idsw, fn_) = m.clear.as_ref().map_or((0, 0), |c| (c.idsw, c.clr_fn));
    format!(
        "{label:<12} {:>8.3} {:>8.3} {:>8.3} {idsw:>6} {fn_:>7}",
        100.0 * m.hota(),
        100.0 * m.mota(),
        100.0 * m.idf1()
    )
}

/// `None` = KITTI.
fn parse_benchmark(s: &str) -> anyhow::Result<Option<Benchmark>> {
    if s.eq_ignore_ascii_case("kitti") {
        return Ok(None);
    }
    Benchmark::parse(s)
        .map(Some)
        .with_context(|| format!("unknown --benchmark {s:?} (MOT15, MOT16, MOT17, MOT20, KITTI)"))
}

/// Whether `path` holds KITTI rows: `--format`, or for `auto` its first non-blank line has no comma.
fn is_kitti(path: &Path, format: Format) -> anyhow::Result<bool> {
    Ok(match format {
        Format::Mot => false,
        Format::Kitti => true,
        Format::Auto => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            text.lines()
                .find(|l| !l.trim().is_empty())
                .is_some_and(|l| !l.contains(','))
        }
    })
}

/// Scores the result files `names` of `dir` with the evaluator's split driver: COMBINED per class
/// (`pedestrian` for MOTChallenge; `car`, `pedestrian` for KITTI).
fn score(
    gt: &Path,
    benchmark: Option<Benchmark>,
    seqmap: Option<&Path>,
    dir: &Path,
    names: &[String],
) -> anyhow::Result<Vec<(&'static str, MotMetrics)>> {
    let rules = match benchmark {
        Some(b) => SplitRules::Mot(b),
        None => SplitRules::Kitti {
            seqmap: seqmap
                .context("--benchmark KITTI needs --seqmap FILE (the frame counts)")?
                .to_path_buf(),
            classes: vec![KittiClass::Car, KittiClass::Pedestrian],
        },
    };
    let mut cfg = SplitConfig::new(rules, gt, dir);
    cfg.sequences = SequenceList::Names(names.to_vec());
    let res = evaluate_split(&cfg)?;
    Ok(res
        .classes
        .into_iter()
        .map(|c| (c.name(), c.combined))
        .collect())
}
