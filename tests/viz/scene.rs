//! The scene generator: determinism, ground truth equal to the rendered pixels, visibility from occlusion,
//! MOTChallenge files that read back.

use crate::common;

use kestrel::BBox;
use kestrel::scene::{FrameFormat, ObjectSpec, Pattern, Scene, SceneConfig, render_scene};
use std::collections::BTreeMap;
use std::path::Path;

fn small() -> SceneConfig {
    SceneConfig {
        width: 192,
        height: 112,
        frames: 16,
        objects: 4,
        seed: 11,
        ..SceneConfig::default()
    }
}

/// A still camera and no sensor noise: world = image coordinates and pixels are exact.
pub(crate) fn still(width: u32, height: u32) -> SceneConfig {
    SceneConfig {
        width,
        height,
        frames: 4,
        objects: 0,
        seed: 5,
        camera_pan: false,
        camera_zoom: false,
        noise: 0.0,
        format: FrameFormat::Png,
        ..SceneConfig::default()
    }
}

fn object(id: u64, x: f64, y: f64, w: f64, h: f64, depth: f64) -> ObjectSpec {
    ObjectSpec {
        id,
        size: (w, h),
        start: (x, y),
        velocity: (0.0, 0.0),
        sway: (0.0, 0.0, 0.0),
        first_frame: 0,
        last_frame: None,
        depth,
        pattern: Pattern::Checker,
        texture_seed: id * 77,
        turns: Vec::new(),
    }
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for sub in ["img1", "gt"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            out.insert(
                format!("{sub}/{}", p.file_name().unwrap().to_string_lossy()),
                std::fs::read(&p).unwrap(),
            );
        }
    }
    out.insert(
        "seqinfo.ini".into(),
        std::fs::read(dir.join("seqinfo.ini")).unwrap(),
    );
    out
}

#[test]
fn same_seed_gives_identical_bytes_and_another_seed_does_not() {
    let (a, b, c) = (
        common::temp_dir("scene-det-a"),
        common::temp_dir("scene-det-b"),
        common::temp_dir("scene-det-c"),
    );
    render_scene(&small(), &a).unwrap();
    render_scene(&small(), &b).unwrap();
    render_scene(
        &SceneConfig {
            seed: 12,
            ..small()
        },
        &c,
    )
    .unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert_eq!(fa.len(), 16 + 2);
    assert!(fa.contains_key("img1/000001.jpg") && fa.contains_key("img1/000016.jpg"));
    assert_eq!(fa, fb, "two renders of the same config differ");
    assert_ne!(fa["img1/000001.jpg"], fc["img1/000001.jpg"]);
    assert_ne!(fa["gt/gt.txt"], fc["gt/gt.txt"]);
    // The in-memory frames are the same as well.
    let s1 = Scene::new(&small()).unwrap();
    let s2 = Scene::new(&small()).unwrap();
    assert_eq!(s1.frame(7).as_raw(), s2.frame(7).as_raw());
}

#[test]
fn a_rerun_into_the_same_folder_leaves_only_its_own_frames() {
    let dir = common::temp_dir("scene-rerun");
    render_scene(&small(), &dir).unwrap();
    std::fs::write(dir.join("img1/notes.txt"), "kept").unwrap();
    // Fewer frames, then another format: the folder must list exactly seqLength frames each time.
    let fewer = SceneConfig {
        frames: 3,
        ..small()
    };
    render_scene(&fewer, &dir).unwrap();
    let listed = |d: &Path| kestrel::io::frames::list_images(&d.join("img1")).unwrap();
    let names: Vec<String> = listed(&dir)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["000001.jpg", "000002.jpg", "000003.jpg"]);
    render_scene(
        &SceneConfig {
            format: FrameFormat::Png,
            ..fewer
        },
        &dir,
    )
    .unwrap();
    assert!(listed(&dir).iter().all(|p| p.extension().unwrap() == "png"));
    assert_eq!(listed(&dir).len(), 3);
    // Files not named like frames are not ours to remove.
    assert!(dir.join("img1/notes.txt").exists());
}

/// The bounding rectangle of pixels that differ between two renders.
fn diff_extent(a: &image::RgbImage, b: &image::RgbImage) -> Option<(u32, u32, u32, u32)> {
    let mut ext: Option<(u32, u32, u32, u32)> = None;
    for (x, y, p) in a.enumerate_pixels() {
        if p != b.get_pixel(x, y) {
            ext = Some(match ext {
                None => (x, y, x + 1, y + 1),
                Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1)),
            });
        }
    }
    ext
}

fn assert_extent_matches(ext: (u32, u32, u32, u32), b: &BBox, what: &str) {
    // The object covers pixel columns floor(x1) .. ceil(x2); an edge pixel with a tiny coverage may round
    // to the background value, hence one pixel of slack.
    let want = [b.x1.floor(), b.y1.floor(), b.x2.ceil(), b.y2.ceil()];
    let got = [ext.0 as f64, ext.1 as f64, ext.2 as f64, ext.3 as f64];
    for i in 0..4 {
        assert!(
            (want[i] - got[i]).abs() <= 1.0,
            "{what}: rendered extent {got:?}, gt box {b:?}"
        );
    }
}

#[test]
fn gt_box_equals_rendered_extent_for_a_hand_placed_object() {
    let cfg = still(160, 120);
    let moving = ObjectSpec {
        velocity: (3.25, -1.5),
        ..object(1, 30.4, 60.7, 41.3, 27.9, 0.0)
    };
    let with = Scene::with_objects(&cfg, vec![moving.clone()]).unwrap();
    let without = Scene::with_objects(&cfg, vec![]).unwrap();
    for k in 0..cfg.frames {
        let gt = with.gt(k);
        assert_eq!(gt.len(), 1);
        let b = gt[0].bbox;
        // Known motion: start + velocity * k.
        let want = BBox::from_tlwh(30.4 + 3.25 * k as f64, 60.7 - 1.5 * k as f64, 41.3, 27.9);
        for (g, w) in b.xyxy().iter().zip(want.xyxy()) {
            assert!((g - w).abs() < 1e-9, "frame {k}: {b:?} != {want:?}");
        }
        assert_eq!(gt[0].visibility, 1.0);
        let ext = diff_extent(&with.frame(k), &without.frame(k)).expect("object not drawn");
        assert_extent_matches(ext, &b, &format!("frame {k}"));
        // Interior pixels are the object's, not the terrain's: the exact pixel range is covered.
        assert!(ext.0 as f64 >= b.x1.floor() && ext.2 as f64 <= b.x2.ceil());
    }
}

#[test]
fn gt_boxes_equal_rendered_extents_with_camera_pan_and_zoom() {
    let cfg = SceneConfig {
        width: 256,
        height: 144,
        frames: 40,
        objects: 6,
        noise: 0.0,
        format: FrameFormat::Png,
        ..SceneConfig::default()
    };
    let scene = Scene::new(&cfg).unwrap();
    let mut checked = 0;
    for k in [0u32, 13, 27, 39] {
        for g in scene.gt(k) {
            if g.visibility < 1.0 || g.bbox.width() < 4.0 || g.bbox.height() < 4.0 {
                continue;
            }
            let others: Vec<ObjectSpec> = scene
                .objects()
                .iter()
                .filter(|o| o.id != g.id)
                .cloned()
                .collect();
            let without = Scene::with_objects(&cfg, others).unwrap();
            let ext = diff_extent(&scene.frame(k), &without.frame(k)).expect("object not drawn");
            assert_extent_matches(ext, &g.bbox, &format!("frame {k} id {}", g.id));
            checked += 1;
        }
    }
    assert!(checked >= 6, "only {checked} fully visible boxes checked");
}

#[test]
fn visibility_of_hand_made_overlaps() {
    let cfg = still(240, 160);
    // A (far) 20..120 x 20..120; B 70..170 x 20..70; C (nearest) 70..170 x 45..95.
    let objs = vec![
        object(1, 20.0, 20.0, 100.0, 100.0, 0.0),
        object(2, 70.0, 20.0, 100.0, 50.0, 1.0),
        object(3, 70.0, 45.0, 100.0, 50.0, 2.0),
    ];
    let scene = Scene::with_objects(&cfg, objs).unwrap();
    let gt = scene.gt(0);
    let vis: Vec<(u64, f64)> = gt.iter().map(|g| (g.id, g.visibility)).collect();
    // A loses B's 50x50 and C's 50x50, which share 50x25: 1 - 3750 / 10000.
    // B loses C's 100x25 of its 100x50. C is in front of everything.
    assert_eq!(vis, vec![(1, 0.625), (2, 0.5), (3, 1.0)]);

    // Two objects only: the far one is half hidden.
    let two = Scene::with_objects(
        &cfg,
        vec![
            object(1, 20.0, 20.0, 100.0, 100.0, 0.0),
            object(2, 70.0, 20.0, 100.0, 100.0, 1.0),
        ],
    )
    .unwrap();
    let v: Vec<f64> = two.gt(0).iter().map(|g| g.visibility).collect();
    assert_eq!(v, vec![0.5, 1.0]);

    // Depth, not id, decides who is in front.
    let swapped = Scene::with_objects(
        &cfg,
        vec![
            object(1, 20.0, 20.0, 100.0, 100.0, 5.0),
            object(2, 70.0, 20.0, 100.0, 100.0, 1.0),
        ],
    )
    .unwrap();
    let v: Vec<f64> = swapped.gt(0).iter().map(|g| g.visibility).collect();
    assert_eq!(v, vec![1.0, 0.5]);

    // The nearer object's pixels are the ones drawn in the overlap.
    let front_only =
        Scene::with_objects(&cfg, vec![object(2, 70.0, 20.0, 100.0, 100.0, 1.0)]).unwrap();
    let (f2, f1) = (two.frame(0), front_only.frame(0));
    for y in 25..115 {
        for x in 75..115 {
            assert_eq!(
                f2.get_pixel(x, y),
                f1.get_pixel(x, y),
                "overlap pixel {x},{y}"
            );
        }
    }
}

#[test]
fn boxes_are_clipped_to_the_image_and_fully_hidden_objects_are_flagged() {
    let cfg = still(100, 80);
    let objs = vec![
        object(1, -30.0, 10.0, 50.0, 40.0, 0.0), // half outside on the left
        object(2, 40.0, 20.0, 20.0, 20.0, 0.0),  // fully hidden by 3
        object(3, 35.0, 15.0, 40.0, 40.0, 1.0),
        object(4, 200.0, 10.0, 10.0, 10.0, 0.0), // outside the image
    ];
    let scene = Scene::with_objects(&cfg, objs).unwrap();
    let gt = scene.gt(0);
    assert_eq!(gt.iter().map(|g| g.id).collect::<Vec<_>>(), vec![1, 2, 3]);
    assert_eq!(gt[0].bbox, BBox::new(0.0, 10.0, 20.0, 50.0));
    // 20 of its 50 columns are inside the image: the border cuts visibility as occlusion does.
    assert_eq!(gt[0].visibility, 0.4);
    assert_eq!(gt[1].visibility, 0.0);
    let rows = scene.gt_rows();
    let hidden = rows.iter().find(|r| r.frame == 1 && r.id == 2).unwrap();
    assert_eq!((hidden.conf, hidden.visibility), (0.0, 0.0));
    assert!(
        rows.iter()
            .filter(|r| r.id != 2)
            .all(|r| r.conf == 1.0 && r.class == 1)
    );
}

#[test]
fn written_files_read_back_with_the_io_readers() {
    let root = common::temp_dir("scene-files");
    let dir = root.join("SYN-01");
    let cfg = SceneConfig {
        name: "SYN-01".into(),
        format: FrameFormat::Png,
        ..small()
    };
    let summary = render_scene(&cfg, &dir).unwrap();
    let info = kestrel::io::seqinfo::SeqInfo::read(&dir.join("seqinfo.ini")).unwrap();
    assert_eq!(info, summary.info);
    assert_eq!(
        (
            info.seq_length,
            info.im_width,
            info.im_height,
            info.im_ext.as_str()
        ),
        (16, 192, 112, ".png")
    );
    let rows = kestrel::io::mot::read_rows(&dir.join("gt/gt.txt")).unwrap();
    let scene = Scene::new(&cfg).unwrap();
    assert_eq!(rows, scene.gt_rows());
    assert_eq!(rows.len(), summary.gt_boxes);
    let images = kestrel::io::frames::list_images(&dir.join("img1")).unwrap();
    assert_eq!(images.len(), 16);
    let img = kestrel::io::frames::load_rgb(&images[3]).unwrap();
    assert_eq!(
        img.as_raw(),
        scene.frame(3).as_raw(),
        "PNG frames are lossless"
    );
    // The folder is a MOTChallenge split of one sequence.
    let seqs = kestrel::io::layout::read_split(&root).unwrap();
    assert_eq!(seqs.len(), 1);
    assert_eq!(
        (seqs[0].name.as_str(), seqs[0].info.seq_length),
        ("SYN-01", 16)
    );
    assert_eq!(seqs[0].gt_path(), dir.join("gt/gt.txt"));
}

#[test]
fn default_scene_has_entries_exits_crossings_and_varied_objects() {
    let cfg = SceneConfig::default();
    let scene = Scene::new(&cfg).unwrap();
    let mut first = BTreeMap::new();
    let mut last = BTreeMap::new();
    let mut occluded = 0;
    for k in 0..cfg.frames {
        for g in scene.gt(k) {
            first.entry(g.id).or_insert(k);
            last.insert(g.id, k);
            if g.visibility < 1.0 {
                occluded += 1;
            }
        }
    }
    assert_eq!(first.len(), cfg.objects as usize, "every object appears");
    assert!(
        first.values().any(|&k| k > 0),
        "some object enters after the first frame"
    );
    assert!(
        last.values().any(|&k| k + 1 < cfg.frames),
        "some object leaves before the end"
    );
    assert!(occluded > 20, "only {occluded} occluded boxes");
    let speeds: Vec<f64> = scene
        .objects()
        .iter()
        .map(|o| o.velocity.0.hypot(o.velocity.1))
        .collect();
    let sizes: Vec<f64> = scene
        .objects()
        .iter()
        .map(|o| o.size.0 * o.size.1)
        .collect();
    let spread = |v: &[f64]| {
        v.iter().cloned().fold(f64::MIN, f64::max) / v.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(
        spread(&speeds) > 1.5 && spread(&sizes) > 2.0,
        "speeds {speeds:?} sizes {sizes:?}"
    );
    // The camera moves and zooms.
    let (c0, c1) = (scene.camera(0), scene.camera(cfg.frames - 1));
    assert!((c0.cx - c1.cx).hypot(c0.cy - c1.cy) > 20.0);
    assert!(scene.camera(cfg.frames / 2).zoom > 1.1);
}

#[test]
fn bad_configs_are_errors_naming_the_field() {
    for (cfg, field) in [
        (
            SceneConfig {
                width: 3,
                ..SceneConfig::default()
            },
            "width",
        ),
        (
            SceneConfig {
                frames: 0,
                ..SceneConfig::default()
            },
            "frames",
        ),
        (
            SceneConfig {
                fps: f64::NAN,
                ..SceneConfig::default()
            },
            "fps",
        ),
        (
            SceneConfig {
                speed: (3.0, 1.0),
                ..SceneConfig::default()
            },
            "speed",
        ),
        (
            SceneConfig {
                jpeg_quality: 0,
                ..SceneConfig::default()
            },
            "jpeg_quality",
        ),
        (
            SceneConfig {
                name: "a/b".into(),
                ..SceneConfig::default()
            },
            "name",
        ),
    ] {
        let err = Scene::new(&cfg).unwrap_err().to_string();
        assert!(err.contains(&format!("`{field}`")), "{err}");
    }
    let dup = Scene::with_objects(&still(64, 64), vec![object(1, 0.0, 0.0, 5.0, 5.0, 0.0); 2]);
    assert!(dup.unwrap_err().to_string().contains("repeated"));
}
