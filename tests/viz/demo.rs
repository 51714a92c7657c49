//! `kestrel demo` at a small size, through the built binary: it finishes, prints the table and where its
//! outputs are, and the outputs exist and parse (results JSON, gt, plots, report, video).

use crate::common;

use std::path::Path;
use std::process::Command;

fn demo(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["demo", "--small", "--quiet", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("running kestrel")
}

#[test]
fn small_demo_writes_a_table_and_outputs_that_parse() {
    let out = common::temp_dir("demo-small");
    let run = demo(&out, &[]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success(),
        "kestrel demo failed:\n{stdout}\n{stderr}"
    );

    // The printed table: a header and one line per run (3 modes: lookback and motion-off at skips 0 and
    // 2, every-frame once), then where the outputs are.
    assert!(
        stdout.contains("latency(ms)") && stdout.contains("IoU TP%") && stdout.contains("HOTA%")
    );
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| {
            l.starts_with("lookback ")
                || l.starts_with("motion-off ")
                || l.starts_with("every-frame ")
        })
        .collect();
    assert_eq!(rows.len(), 5, "{stdout}");
    assert!(stdout.contains(&out.join("report.html").display().to_string()));

    // results.json: every run with finite figures in range.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 5);
    for r in runs {
        for key in ["iou_tp", "ncd_tp", "hota", "idf1"] {
            let v = r[key].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{key} = {v}");
        }
        for key in ["latency_ms_mean", "fps", "compute_ms_per_frame"] {
            let v = r[key].as_f64().unwrap();
            assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
        }
    }
    let get = |mode: &str, skip: u64| {
        runs.iter()
            .find(|r| r["mode"] == mode && r["skip"] == skip)
            .unwrap_or_else(|| panic!("no run {mode} {skip}"))
    };
    // The papers' shape on the small scene: every-frame waits for the detector (D = 30 ms) on every frame,
    // look-back does not; at skip 2 marching the stale boxes beats showing them as they are.
    let every = get("every-frame", 0);
    assert!((every["wait_ms_mean"].as_f64().unwrap() - 30.0).abs() < 1e-6);
    let lb2 = get("lookback", 2);
    assert!(
        lb2["latency_ms_mean"].as_f64().unwrap() < 0.5 * every["latency_ms_mean"].as_f64().unwrap()
    );
    assert!(lb2["iou_tp"].as_f64().unwrap() > get("motion-off", 2)["iou_tp"].as_f64().unwrap());
    assert!(json["ncd_threshold"].as_f64().unwrap() > 0.0);

    // The scene in MOTChallenge layout reads back.
    let seq = out.join("sequence");
    let info = kestrel::io::seqinfo::SeqInfo::read(&seq.join("seqinfo.ini")).unwrap();
    assert_eq!(
        (info.seq_length, info.im_width, info.im_height),
        (30, 256, 144)
    );
    assert!(
        !kestrel::io::mot::read_rows(&seq.join("gt/gt.txt"))
            .unwrap()
            .is_empty()
    );
    assert_eq!(
        kestrel::io::frames::list_images(&seq.join("img1"))
            .unwrap()
            .len(),
        30
    );

    // Plots decode; the report is one self-contained page with the table, plots and preview.
    for name in ["latency", "iou_tp", "ncd_tp", "hota", "fps"] {
        let img = image::open(out.join(format!("plots/{name}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (1200, 520));
        assert!(
            std::fs::read_to_string(out.join(format!("plots/{name}.svg")))
                .unwrap()
                .contains("<svg")
        );
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert!(
        html.contains("<table>")
            && html.matches("<svg").count() >= 5
            && html.contains("class=\"anim\"")
    );
    // It opens with the takeaway of this run, computed from results.json's figures, and names the modes.
    let ms = |m: &str, s: u64| 100.0 * get(m, s)["iou_tp"].as_f64().unwrap();
    let lb_cost = lb2["latency_ms_mean"]
        .as_f64()
        .unwrap()
        .max(lb2["compute_ms_per_frame"].as_f64().unwrap());
    let every_ms = every["latency_ms_mean"].as_f64().unwrap();
    // The latency clause is left out when the look-back run cost nothing measurable (a zero in the
    // figures), as the report does.
    let ratio = if lb_cost > 0.0 && every_ms > 0.0 {
        format!(
            ", answering every frame in {lb_cost:.1} ms (1/{:.0} of every-frame&#39;s {every_ms:.0} ms wait)",
            every_ms / lb_cost
        )
    } else {
        String::new()
    };
    let takeaway = format!(
        "At skip 2, lookback keeps {:.1} % IoU TP against {:.1} % without motion (motion-off) and {:.1} % \
         for every-frame{ratio}.",
        ms("lookback", 2),
        ms("motion-off", 2),
        ms("every-frame", 0),
    );
    assert!(html.contains(&takeaway), "{takeaway}\n{html}");
    assert!(html.contains("late boxes shown as they arrive, unmoved"));
    assert!(html.contains("every-frame (skip 0, drawn flat)"));
    // The preview's panels are the modes that were run, stale answers first.
    assert!(html.contains("Left to right: motion-off, lookback."));
    assert!(
        !html.contains("src=\"http"),
        "the report must not load anything from the network"
    );

    // The annotated video: frames of the scene side by side (ffmpeg), or PNG frames without it.
    let video = out.join("preview.mp4");
    if kestrel::viz::video::ffmpeg_available(Path::new("ffmpeg")) {
        if kestrel::viz::video::ffmpeg_available(Path::new("ffprobe")) {
            assert_eq!(kestrel::viz::video::probe_frame_count(&video).unwrap(), 30);
        }
    } else {
        common::skip(
            "ffmpeg is not installed: checking the PNG fallback only (CI installs ffmpeg)",
        );
        assert_eq!(
            kestrel::io::frames::list_images(&out.join("preview_frames"))
                .unwrap()
                .len(),
            30
        );
    }
}

#[test]
fn bad_flags_are_errors_with_a_non_zero_exit() {
    let out = common::temp_dir("demo-bad");
    let run = demo(&out, &["--modes", "nonsense"]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("unknown look-back mode"));
    let run = demo(&out, &["--det-ms=-3"]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("detector time"));
}

/// The full-size scene (the README's demo) under the virtual clock, which makes every figure the same on
/// every run: the papers' shape, as docs/demo.md reports it.
#[test]
fn full_scene_shows_the_papers_shape() {
    let out = common::temp_dir("demo-full-shape");
    let run = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["demo", "--quiet", "--no-video", "--out"])
        .arg(&out)
        .args([
            "--modes",
            "lookback,lookback-plus,motion-off,every-frame",
            "--skips",
            "0,1,2,4,9",
        ])
        .output()
        .expect("running kestrel");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    let get = |mode: &str, skip: u64, key: &str| {
        runs.iter()
            .find(|r| r["mode"] == mode && r["skip"] == skip)
            .unwrap_or_else(|| panic!("no run {mode} {skip}"))[key]
            .as_f64()
            .unwrap()
    };
    // Look-back answers every frame without waiting for the detector; every-frame waits D = 30 ms.
    assert!((get("every-frame", 0, "wait_ms_mean") - 30.0).abs() < 1e-6);
    for s in [0, 1, 2, 4, 9] {
        for m in ["lookback", "lookback-plus"] {
            assert_eq!(get(m, s, "wait_ms_mean"), 0.0, "{m} skip {s}");
        }
    }
    // Motion-off falls below look-back once its boxes are stale; lookback-plus is above both from skip 2.
    // At skip 1 lookback-plus shows a new object only once the next answer confirms it (ByteTrack's rule
    // for identities), which IoU TP, blind to false tracks, counts as a loss (93.37 % against motion-off's
    // 95.10 % and lookback's 94.80 %); HOTA counts both, and there it is well above them.
    for s in [2, 4, 9] {
        let off = get("motion-off", s, "iou_tp");
        assert!(off < get("lookback", s, "iou_tp"), "skip {s}");
    }
    for s in [2, 4, 9] {
        let plus = get("lookback-plus", s, "iou_tp");
        assert!(plus > get("motion-off", s, "iou_tp"), "skip {s}");
        assert!(plus >= get("lookback", s, "iou_tp"), "skip {s}");
    }
    for m in ["motion-off", "lookback"] {
        assert!(get("lookback-plus", 1, "hota") > get(m, 1, "hota"), "{m}");
    }
    // Accuracy falls gradually: lookback-plus loses under 4 points of IoU TP per skip over 0..9, while
    // motion-off loses over 8.
    let per_skip = |m: &str| (get(m, 0, "iou_tp") - get(m, 9, "iou_tp")) / 9.0;
    assert!(
        per_skip("lookback-plus") < 0.04,
        "{}",
        per_skip("lookback-plus")
    );
    assert!(per_skip("motion-off") > 0.08, "{}", per_skip("motion-off"));
}
