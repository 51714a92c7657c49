//! `kestrel scene`: renders a synthetic sequence with ground truth in MOTChallenge layout.

use clap::ValueEnum;
use kestrel::io::mot::{WriteOptions, write_detections};
use kestrel::scene::{FrameFormat, HiddenMotion, Scene, SceneConfig, write_scene};
use std::path::PathBuf;

/// Image format of the frames.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Format {
    /// JPEG frames (`img1/000001.jpg`).
    Jpg,
    /// PNG frames (`img1/000001.png`).
    Png,
}

/// Flags of `kestrel scene`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output sequence folder (gets img1/, gt/gt.txt and seqinfo.ini).
    #[arg(long, default_value = "kestrel-scene")]
    pub out: PathBuf,
    /// Sequence name written to seqinfo.ini.
    #[arg(long, default_value = "kestrel-scene")]
    pub name: String,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 360)]
    pub height: u32,
    /// Number of frames.
    #[arg(long, default_value_t = 150)]
    pub frames: u32,
    /// Number of moving objects (they come in pairs that cross each other).
    #[arg(long, default_value_t = 8)]
    pub objects: u32,
    /// Random seed: the same seed and sizes give the same scene, byte for byte.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Keep the camera still (no drone-like pan).
    #[arg(long)]
    pub no_pan: bool,
    /// Keep the zoom fixed.
    #[arg(long)]
    pub no_zoom: bool,
    /// Frame rate written to seqinfo.ini.
    #[arg(long, default_value_t = 30.0, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub fps: f64,
    /// Sensor noise amplitude in grey levels (uniform, per channel and frame).
    #[arg(long, default_value_t = 2.0, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub noise: f64,
    /// Slowest object speed in pixels per frame.
    #[arg(long, default_value_t = 0.6, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub min_speed: f64,
    /// Fastest object speed in pixels per frame.
    #[arg(long, default_value_t = 3.5, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub max_speed: f64,
    /// Frame file format.
    #[arg(long, value_enum, default_value = "jpg")]
    pub format: Format,
    /// JPEG quality (1-100).
    #[arg(long, default_value_t = 92)]
    pub jpeg_quality: u8,
    /// Static occluders (pillars in front of everything, not objects themselves), each with a pair of
    /// similar-size people of distinct colours that meet behind it, each less than half visible for
    /// --min-hidden to --max-hidden frames (ids after the --objects ones). 0 adds nothing.
    #[arg(long, default_value_t = 0)]
    pub occluders: u32,
    /// Fewest frames an occluded pair is less than half visible.
    #[arg(long, default_value_t = 10)]
    pub min_hidden: u32,
    /// Most frames an occluded pair is less than half visible.
    #[arg(long, default_value_t = 40)]
    pub max_hidden: u32,
    /// What occluded pairs do while hidden: turn-back (meet and walk back: a constant-velocity
    /// prediction expects each where the other comes out), swap-lanes (side by side, they swap lanes),
    /// straight (they pass: the control), mixed (turn-back and swap-lanes by turns).
    #[arg(long, value_enum, default_value = "mixed")]
    pub hidden_motion: Motion,
    /// Also write det/det.txt: the ground-truth box of every object at least this visible (0-1), with
    /// score 0.6 + 0.4 * visibility, as a detector that sees only what is visible would report it.
    #[arg(long, value_name = "VIS", value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub det_visibility: Option<f64>,
    /// With --det-visibility: move each box edge by a seeded uniform draw in [-J, J] times the box's width
    /// or height (0-0.2).
    #[arg(long, value_name = "J", default_value_t = 0.0, requires = "det_visibility", value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub det_jitter: f64,
}

/// What occluded pairs do while hidden (`--hidden-motion`).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Motion {
    /// Meet at the occluder's centre and walk back.
    TurnBack,
    /// Walk side by side and swap lanes.
    SwapLanes,
    /// Pass each other in straight lines.
    Straight,
    /// turn-back behind the first, third, ... occluder, swap-lanes behind the others.
    Mixed,
}

impl Args {
    /// The library config these flags describe.
    pub fn config(&self) -> SceneConfig {
        SceneConfig {
            name: self.name.clone(),
            width: self.width,
            height: self.height,
            frames: self.frames,
            objects: self.objects,
            seed: self.seed,
            camera_pan: !self.no_pan,
            camera_zoom: !self.no_zoom,
            fps: self.fps,
            noise: self.noise,
            speed: (self.min_speed, self.max_speed),
            format: match self.format {
                Format::Jpg => FrameFormat::Jpeg,
                Format::Png => FrameFormat::Png,
            },
            jpeg_quality: self.jpeg_quality,
            occluders: self.occluders,
            hidden_frames: (self.min_hidden, self.max_hidden),
            hidden_motion: match self.hidden_motion {
                Motion::TurnBack => HiddenMotion::TurnBack,
                Motion::SwapLanes => HiddenMotion::SwapLanes,
                Motion::Straight => HiddenMotion::Straight,
                Motion::Mixed => HiddenMotion::Mixed,
            },
            ..SceneConfig::default()
        }
    }
}

/// Runs `kestrel scene`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = args.config();
    cfg.validate()?;
    let scene = Scene::new(&cfg)?;
    // Checked before anything is written.
    let dets = args
        .det_visibility
        .map(|v| scene.detection_rows(v, args.det_jitter))
        .transpose()?;
    let bar = super::progress::bar("rendering", Some(cfg.frames as u64), "frames", true);
    let summary = write_scene(&scene, &args.out, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if let Some(rows) = &dets {
        let dir = args.out.join("det");
        kestrel::io::atomic::create_output_dir(&dir)?;
        write_detections(&dir.join("det.txt"), rows, &WriteOptions::default())?;
    }
    println!(
        "wrote {} frames ({}x{}), {} objects, {} ground-truth boxes ({} partly hidden, {} fully hidden) to {}",
        summary.info.seq_length,
        summary.info.im_width,
        summary.info.im_height,
        summary.objects,
        summary.gt_boxes,
        summary.occluded_boxes,
        summary.hidden_boxes,
        summary.dir.display()
    );
    if let Some(rows) = &dets {
        println!(
            "wrote {} detections to {}",
            rows.len(),
            args.out.join("det/det.txt").display()
        );
    }
    Ok(())
}
