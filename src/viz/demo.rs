//! The demo's pages: from a [`DemoResult`] (what [`lookback::demo::run_demo`](crate::lookback::demo::run_demo)
//! computed), the plots of its table, the annotated side-by-side preview (a video and the report's
//! animation), the self-contained `report.html` and `results.json`.

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic_bytes;
use crate::io::frames::load_rgb;
use crate::lookback::Mode;
use crate::lookback::demo::{
    DemoConfig, DemoOutputs, DemoProgress, DemoResult, DemoRun, Preview, results_json,
};
use crate::viz::draw::{Annotator, draw_dashed_box};
use crate::viz::plot::{LinePlot, Plot, Series};
use crate::viz::report::{Animation, Block, Report, Table};
use crate::viz::video::{VideoOptions, VideoOutput, VideoWriter};
use image::{Rgb, RgbImage};
use std::path::PathBuf;
use std::time::Instant;

/// Writes the demo's outputs into `cfg.out`: `plots/` (PNG and SVG), `preview.mp4` (or PNG frames
/// without ffmpeg; with `cfg.video`), `report.html` and `results.json`; sets the result's `outputs_s` and
/// `total_s`.
pub fn write_outputs(
    cfg: &DemoConfig,
    result: &mut DemoResult,
    progress: &dyn DemoProgress,
) -> Result<DemoOutputs> {
    let t = Instant::now();
    let plots_dir = cfg.out.join("plots");
    std::fs::create_dir_all(&plots_dir).map_err(|e| Error::io(&plots_dir, e))?;
    let plots = result_plots(cfg, &result.runs);
    let mut plot_files = Vec::new();
    let mut svgs = Vec::new();
    for (name, plot) in &plots {
        let png = plots_dir.join(format!("{name}.png"));
        let svg = plots_dir.join(format!("{name}.svg"));
        plot.write_png(&png, PLOT_SIZE.0, PLOT_SIZE.1)?;
        let text = plot.to_svg(PLOT_SIZE.0, PLOT_SIZE.1)?;
        write_atomic_bytes(&svg, text.as_bytes())?;
        plot_files.push(png);
        plot_files.push(svg);
        svgs.push(text);
    }
    let (video, video_notice, anim) = preview(cfg, result, progress)?;
    let outputs = DemoOutputs {
        report: cfg.out.join("report.html"),
        json: cfg.out.join("results.json"),
        sequence: cfg.out.join("sequence"),
        plots: plot_files,
        video,
        video_notice,
    };
    result.timings.outputs_s = t.elapsed().as_secs_f64();
    result.timings.total_s = result.started.elapsed().as_secs_f64();
    write_atomic_bytes(
        &outputs.json,
        serde_json::to_string_pretty(&results_json(cfg, result, &outputs))
            .unwrap_or_default()
            .as_bytes(),
    )?;
    build_report(cfg, result, &outputs, &plots, &svgs, anim).write(&outputs.report)?;
    Ok(outputs)
}

/// The preview: every frame with the preview runs side by side (ground truth dashed), written as a video
/// when `cfg.video`; returns the video's path, why it is PNG frames (ffmpeg missing), and the report's
/// animation (at most `preview_frames` frames, evenly picked).
fn preview(
    cfg: &DemoConfig,
    result: &DemoResult,
    progress: &dyn DemoProgress,
) -> Result<(Option<PathBuf>, Option<String>, Option<Animation>)> {
    let panels: &[Preview] = &result.previews;
    if panels.is_empty() {
        return Ok((None, None, None));
    }
    let paths = &result.frames;
    let n = paths.len();
    let every = n.div_ceil(cfg.preview_frames.max(1)).max(1);
    let mut video_notice = None;
    let mut writer = if cfg.video {
        let w = cfg.scene.width * panels.len() as u32;
        let opts = VideoOptions {
            fps: cfg.scene.fps,
            ..VideoOptions::default()
        };
        let vw = VideoWriter::create(&cfg.out.join("preview.mp4"), w, cfg.scene.height, &opts)?;
        video_notice = vw.notice().map(str::to_string);
        Some(vw)
    } else {
        None
    };
    let mut annotators: Vec<Annotator> = panels
        .iter()
        .map(|_| Annotator::for_width(12, cfg.scene.width))
        .collect();
    let by_frame: Vec<Vec<Option<&crate::lookback::FrameOutput>>> = panels
        .iter()
        .map(|panel| {
            let mut v = vec![None; n];
            for f in &panel.output.frames {
                if f.frame < n {
                    v[f.frame] = Some(f);
                }
            }
            v
        })
        .collect();
    let mut anim_frames = Vec::new();
    progress.stage("drawing the preview", n as u64);
    for (k, path) in paths.iter().enumerate() {
        let base = load_rgb(path)?;
        let mut canvas = RgbImage::new(cfg.scene.width * panels.len() as u32, cfg.scene.height);
        for (p, panel) in panels.iter().enumerate() {
            let mut img = base.clone();
            for g in &result.gt[k] {
                draw_dashed_box(&mut img, &g.bbox, Rgb([255, 255, 255]));
            }
            let f = by_frame[p][k];
            let tracks = f.map(|f| f.tracks.as_slice()).unwrap_or(&[]);
            let lines = vec![
                format!(
                    "{} | skip {} | frame {}/{n}",
                    panel.mode.name(),
                    panel.skip,
                    k + 1
                ),
                format!(
                    "latency {:.1} ms | answers {} frames late",
                    f.map_or(0.0, |f| f.latency_ms) + panel.compute_ms_per_frame,
                    panel.skip + 1
                ),
            ];
            annotators[p].annotate(&mut img, tracks, &lines);
            image::imageops::replace(&mut canvas, &img, (p as u32 * cfg.scene.width) as i64, 0);
        }
        if let Some(w) = writer.as_mut() {
            w.write_frame(&canvas)?;
        }
        if k % every == 0 {
            anim_frames.push(canvas);
        }
        progress.tick();
    }
    let video = match writer {
        Some(w) => Some(match w.finish()? {
            VideoOutput::Video { path, .. } => path,
            VideoOutput::Frames { dir, .. } => dir,
        }),
        None => None,
    };
    if anim_frames.is_empty() {
        return Ok((video, video_notice, None));
    }
    let names: Vec<&str> = panels.iter().map(|p| p.mode.name()).collect();
    let fps = cfg.scene.fps / every as f64;
    let caption = format!(
        "Left to right: {}. Ground truth dashed white; tracker boxes, ids and trails in each id's \
         colour.",
        names.join(", ")
    );
    let anim = Animation::from_frames(
        &caption,
        &anim_frames,
        fps,
        cfg.preview_width * panels.len() as u32,
        75,
    )?;
    Ok((video, video_notice, Some(anim)))
}

/// The plots of a result: latency, FPS, IoU TP, NCD TP and HOTA against the skip, one line per mode.
pub fn result_plots(cfg: &DemoConfig, runs: &[DemoRun]) -> Vec<(&'static str, Plot)> {
    let metric =
        |name: &'static str, title: &str, y: &str, f: &dyn Fn(&DemoRun) -> f64, pct: bool| {
            let mut series = Vec::new();
            for m in &cfg.modes {
                let mine: Vec<&DemoRun> = runs.iter().filter(|r| r.mode == m.name()).collect();
                let points: Vec<(f64, f64)> = if *m == Mode::EveryFrame {
                    // every-frame ignores the skip: drawn flat across the swept skips.
                    let mut all: Vec<u32> = cfg
                        .skips
                        .iter()
                        .chain(&cfg.baseline_skips)
                        .copied()
                        .collect();
                    all.sort_unstable();
                    all.dedup();
                    mine.first()
                        .map(|r| all.iter().map(|&s| (s as f64, f(r))).collect())
                        .unwrap_or_default()
                } else {
                    mine.iter().map(|r| (r.skip as f64, f(r))).collect()
                };
                series.push(Series {
                    name: series_name(*m),
                    points,
                });
            }
            (
                name,
                Plot::Line(LinePlot {
                    title: title.to_string(),
                    x_label: "skip (frames between detector looks)".into(),
                    y_label: y.to_string(),
                    series,
                    y_range: if pct { Some((0.0, 100.0)) } else { None },
                }),
            )
        };
    vec![
        metric(
            "latency",
            "Latency vs skip",
            "mean latency (ms)",
            &|r| r.latency_ms_mean,
            false,
        ),
        metric(
            "iou_tp",
            "IoU TP (IoU > 0.5) vs skip",
            "IoU TP (%)",
            &|r| 100.0 * r.iou_tp,
            true,
        ),
        metric(
            "ncd_tp",
            "NCD TP vs skip",
            "NCD TP (%)",
            &|r| 100.0 * r.ncd_tp,
            true,
        ),
        metric(
            "hota",
            "HOTA vs skip",
            "HOTA (%)",
            &|r| 100.0 * r.hota,
            true,
        ),
        metric("fps", "Output rate vs skip", "FPS (Hz)", &|r| r.fps, false),
    ]
}

/// The plots' size in pixels: the report shows each at the page's full width (up to 1,280 px).
const PLOT_SIZE: (u32, u32) = (1200, 520);

/// A mode's name in the plots' legends: `every-frame` runs at skip 0 only (it detects every frame) and is
/// drawn flat across the skips, so its label says so.
fn series_name(m: Mode) -> String {
    match m {
        Mode::EveryFrame => "every-frame (skip 0, drawn flat)".to_string(),
        m => m.name().to_string(),
    }
}

/// What each mode is, in one line (the report's legend to the names in its plots and table).
pub fn mode_line(m: Mode) -> &'static str {
    match m {
        Mode::Lookback => {
            "the published look-back tracker (YOLBO): each box follows one flow point; a late answer is marched to the present by the motion summed while the detector worked"
        }
        Mode::LookbackPlus => {
            "kestrel's look-back: ~30 flow points per box, median motion, a new object caught up through the cached frames, sizes smoothed"
        }
        Mode::MotionOff => {
            "late boxes shown as they arrive, unmoved: what look-back is measured against"
        }
        Mode::RoiEveryFrame => {
            "corners picked in every box on every frame (Glimpse-like); a late answer re-tracked frame by frame"
        }
        Mode::FullFrameFlow => {
            "400 corners over the whole frame; each box moves with the points that started inside it"
        }
        Mode::EveryFrame => {
            "detect every frame and wait for each answer: the accuracy ceiling, at a latency of one inference"
        }
        Mode::InterpDelayed => {
            "boxes interpolated between answers, each frame's output held back until its key frame's answer is in"
        }
    }
}

/// The report's opening line, computed from the runs: at the preview skip (else the largest swept skip
/// below it), lookback-plus's (else lookback's) IoU TP against motion-off's and every-frame's, and its
/// latency against every-frame's. `None` when the runs lack those modes.
pub fn takeaway(cfg: &DemoConfig, runs: &[DemoRun]) -> Option<String> {
    let find = |m: Mode, skip: Option<u32>| {
        runs.iter()
            .find(|r| r.mode == m.name() && skip.is_none_or(|s| r.skip == s))
    };
    let every = find(Mode::EveryFrame, None)?;
    let mode = [Mode::LookbackPlus, Mode::Lookback]
        .into_iter()
        .find(|&m| runs.iter().any(|r| r.mode == m.name()))?;
    let skip = runs
        .iter()
        .filter(|r| r.mode == mode.name() && r.skip <= cfg.preview_skip.max(1))
        .map(|r| r.skip)
        .max()?;
    let flow = find(mode, Some(skip))?;
    let off = find(Mode::MotionOff, Some(skip))
        .map(|o| {
            format!(
                " against {:.1} % without motion (motion-off)",
                100.0 * o.iou_tp
            )
        })
        .unwrap_or_default();
    // Under the virtual clock a motion mode waits for nothing; what it costs is its own compute.
    let cost = flow.latency_ms_mean.max(flow.compute_ms_per_frame);
    let ratio = if cost > 0.0 && every.latency_ms_mean > 0.0 {
        format!(
            ", answering every frame in {cost:.1} ms (1/{:.0} of every-frame's {:.0} ms wait)",
            every.latency_ms_mean / cost,
            every.latency_ms_mean
        )
    } else {
        String::new()
    };
    Some(format!(
        "At skip {skip}, {} keeps {:.1} % IoU TP{off} and {:.1} % for every-frame{ratio}.",
        mode.name(),
        100.0 * flow.iou_tp,
        100.0 * every.iou_tp,
    ))
}

fn pct(v: f64) -> String {
    format!("{:.2}", 100.0 * v)
}

/// The report page of a result.
pub fn build_report(
    cfg: &DemoConfig,
    r: &DemoResult,
    outputs: &DemoOutputs,
    plots: &[(&'static str, Plot)],
    svgs: &[String],
    anim: Option<Animation>,
) -> Report {
    let mut rep = Report::new("kestrel demo: look-back tracking on a synthetic drone scene");
    if let Some(t) = takeaway(cfg, &r.runs) {
        rep.push(Block::Paragraph(t));
    }
    rep.push(Block::Paragraph(format!(
        "A {}x{} scene of {} frames with {} moving objects ({} ground-truth boxes, {} partly hidden), seen by a \
         camera that pans and zooms. A simulated detector (ground truth with {:.0}% box noise, {:.0}% misses, \
         {:.1} false positives per frame) takes D = {} ms per frame. At skip s the detector looks at every \
         (s+1)-th frame and its answer arrives s+1 frames later; look-back marches the stale boxes to the \
         present with optical flow on the rendered pixels.",
        cfg.scene.width,
        cfg.scene.height,
        cfg.scene.frames,
        r.scene.objects,
        r.scene.gt_boxes,
        r.scene.occluded_boxes,
        100.0 * cfg.detector.noise,
        100.0 * cfg.detector.miss_rate,
        cfg.detector.false_positives,
        cfg.detector_ms
    )));
    rep.push(Block::Table(Table {
        caption: "The modes".into(),
        headers: vec!["mode".into(), "what it is".into()],
        rows: cfg
            .modes
            .iter()
            .map(|&m| vec![m.name().to_string(), mode_line(m).to_string()])
            .collect(),
        group_column: None,
    }));
    if let Some(a) = anim {
        rep.push(Block::Heading(format!(
            "Preview at skip {}",
            cfg.preview_skip
        )));
        rep.push(Block::Animation(a));
    }
    rep.push(Block::Heading(
        "Latency and accuracy against the skip".into(),
    ));
    for ((name, _), svg) in plots.iter().zip(svgs) {
        rep.push(Block::Svg {
            caption: format!("plots/{name}.svg"),
            svg: svg.clone(),
        });
    }
    rep.push(Block::Heading("Results".into()));
    let rows = r
        .runs
        .iter()
        .map(|x| {
            vec![
                x.mode.clone(),
                x.skip.to_string(),
                format!("{:.2}", x.latency_ms_mean),
                format!("{:.2}", x.latency_ms_p99),
                pct(x.iou_tp),
                pct(x.ncd_tp),
                format!("{:.1}", x.fps),
                pct(x.hota),
                pct(x.idf1),
                pct(x.mota),
                x.detector_answers.to_string(),
                format!("{:.2}", x.compute_ms_per_frame),
            ]
        })
        .collect();
    rep.push(Block::Table(Table {
        caption: format!(
            "Per mode and skip. NCD TP threshold {:.4} (calibrated on {}: as many NCD as IoU TPs).",
            r.ncd_threshold, r.reference
        ),
        headers: [
            "mode",
            "skip",
            "latency (ms)",
            "p99 (ms)",
            "IoU TP (%)",
            "NCD TP (%)",
            "FPS (Hz)",
            "HOTA (%)",
            "IDF1 (%)",
            "MOTA (%)",
            "detector answers",
            "cpu ms/frame",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        rows,
        group_column: Some(0),
    }));
    rep.push(Block::Paragraph(
        "Latency: frame read to output under the virtual clock (waits for the detector; the tracker's own \
         compute is in the last column, measured on this machine with all runs sharing its cores). IoU TP / \
         NCD TP: per visible ground-truth box, the best-overlapping output box of its frame. HOTA / IDF1 / \
         MOTA: TrackEval-exact, MOT17 rules. See docs/demo.md."
            .into(),
    ));
    let mut links = vec![(
        "results.json (raw numbers)".to_string(),
        "results.json".to_string(),
    )];
    if let Some(v) = &outputs.video {
        let rel = v
            .strip_prefix(&cfg.out)
            .unwrap_or(v)
            .to_string_lossy()
            .into_owned();
        links.push((format!("annotated video ({rel})"), rel));
    }
    links.push((
        "the scene (MOTChallenge layout)".into(),
        "sequence/seqinfo.ini".into(),
    ));
    links.push(("ground truth".into(), "sequence/gt/gt.txt".into()));
    rep.push(Block::Heading("Files".into()));
    rep.push(Block::Links(links));
    rep.push(Block::Code(format!(
        "cargo run --release -- demo --out {}\n# stage times (s): scene {:.1}, decode {:.1}, runs {:.1}, scoring {:.1}, outputs {:.1}",
        cfg.out.display(),
        r.timings.scene_s,
        r.timings.prepare_s,
        r.timings.runs_s,
        r.timings.score_s,
        r.timings.outputs_s
    )));
    rep
}
