//! `kestrel scene`: renders a synthetic sequence with ground truth in MOTChallenge layout.

use clap::ValueEnum;
use kestrel::scene::{FrameFormat, SceneConfig, render_scene_with_progress};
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
            ..SceneConfig::default()
        }
    }
}

/// Runs `kestrel scene`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = args.config();
    cfg.validate()?;
    let bar = super::progress::bar("rendering", Some(cfg.frames as u64), "frames", true);
    let summary = render_scene_with_progress(&cfg, &args.out, &|| bar.inc(1))?;
    bar.finish_and_clear();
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
    Ok(())
}
