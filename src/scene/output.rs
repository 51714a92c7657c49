//! The MOTChallenge folder of a scene: `img1/` frames, `gt/gt.txt` and `seqinfo.ini`.

use super::{Scene, SceneConfig};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic_bytes;
use crate::io::seqinfo::SeqInfo;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

impl Scene {
    /// The `seqinfo.ini` of the rendered sequence.
    pub fn seqinfo(&self) -> SeqInfo {
        SeqInfo {
            name: self.cfg.name.clone(),
            im_dir: "img1".to_string(),
            frame_rate: self.cfg.fps,
            seq_length: self.cfg.frames,
            im_width: self.cfg.width,
            im_height: self.cfg.height,
            im_ext: self.cfg.format.extension().to_string(),
        }
    }
}

/// What [`render_scene`] wrote.
#[derive(Debug, Clone)]
pub struct SceneSummary {
    /// The sequence folder.
    pub dir: PathBuf,
    /// Its `seqinfo.ini`.
    pub info: SeqInfo,
    /// Number of objects.
    pub objects: usize,
    /// Number of ground-truth boxes.
    pub gt_boxes: usize,
    /// Boxes partly hidden by a nearer object (visibility < 1).
    pub occluded_boxes: usize,
    /// Boxes fully hidden (visibility 0, written with conf 0).
    pub hidden_boxes: usize,
}

/// Renders the scene of `cfg` into `out_dir` in MOTChallenge layout: `img1/000001.jpg...`, `gt/gt.txt`
/// (9 columns: frame, id, left, top, width, height, conf, class, visibility) and `seqinfo.ini`.
pub fn render_scene(cfg: &SceneConfig, out_dir: &Path) -> Result<SceneSummary> {
    render_scene_with_progress(cfg, out_dir, &|| {})
}

/// [`render_scene`], calling `tick` once per frame written (from worker threads).
pub fn render_scene_with_progress(
    cfg: &SceneConfig,
    out_dir: &Path,
    tick: &(dyn Fn() + Sync),
) -> Result<SceneSummary> {
    let scene = Scene::new(cfg)?;
    write_scene(&scene, out_dir, tick)
}

/// Removes the frames an earlier scene left in `img_dir` (files named like ours, `NNNNNN.jpg` or `.png`,
/// that this scene of `frames` frames in format `ext` did not write), so that a re-run into the same
/// folder leaves exactly its own frames: a folder listing must agree with `seqLength`. Other files are
/// left alone.
fn remove_stale_frames(img_dir: &Path, frames: u32, ext: &str) -> Result<()> {
    let entries = std::fs::read_dir(img_dir).map_err(|e| Error::io(img_dir, e))?;
    for entry in entries {
        let path = entry.map_err(|e| Error::io(img_dir, e))?.path();
        let (Some(stem), Some(e)) = (
            path.file_stem().and_then(|s| s.to_str()),
            path.extension().and_then(|s| s.to_str()),
        ) else {
            continue;
        };
        if stem.len() != 6 || !stem.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let ours = matches!(e, "jpg" | "png");
        let n: u32 = stem.parse().unwrap_or(0);
        let current = format!(".{e}") == ext && (1..=frames).contains(&n);
        if ours && !current && path.is_file() {
            std::fs::remove_file(&path).map_err(|err| Error::io(&path, err))?;
        }
    }
    Ok(())
}

/// Writes an existing scene (random or hand-made) into `out_dir` in MOTChallenge layout; frames an earlier
/// scene left in `out_dir/img1` are removed.
pub fn write_scene(
    scene: &Scene,
    out_dir: &Path,
    tick: &(dyn Fn() + Sync),
) -> Result<SceneSummary> {
    let cfg = scene.config();
    let img_dir = out_dir.join("img1");
    let gt_dir = out_dir.join("gt");
    for d in [&img_dir, &gt_dir] {
        crate::io::atomic::create_output_dir(d)?;
    }
    let ext = cfg.format.extension();
    (0..cfg.frames).into_par_iter().try_for_each(|k| {
        let bytes = scene.encode_frame(k)?;
        let path = img_dir.join(format!("{:06}{ext}", k + 1));
        write_atomic_bytes(&path, &bytes)?;
        tick();
        Ok::<(), Error>(())
    })?;
    remove_stale_frames(&img_dir, cfg.frames, ext)?;
    let rows = scene.gt_rows();
    // Full precision: the file holds exactly the boxes `Scene::gt` returns.
    crate::io::mot::write_gt(
        &gt_dir.join("gt.txt"),
        &rows,
        &crate::io::mot::WriteOptions::default(),
    )?;
    let info = scene.seqinfo();
    info.write(&out_dir.join("seqinfo.ini"))?;
    Ok(SceneSummary {
        dir: out_dir.to_path_buf(),
        info,
        objects: scene.objects().len(),
        gt_boxes: rows.len(),
        occluded_boxes: rows.iter().filter(|r| r.visibility < 1.0).count(),
        hidden_boxes: rows.iter().filter(|r| r.visibility <= 0.0).count(),
    })
}
