//! Visualisation: plots decode as images of the asked size, annotated frames, the ffmpeg encoder (frame
//! count checked with ffprobe) and its PNG fallback, and the self-contained HTML report.

use crate::common;

use image::Rgb;
use kestrel::scene::{Scene, SceneConfig};
use kestrel::viz::draw::{Annotator, draw_box, id_colour};
use kestrel::viz::plot::{BarChart, LinePlot, PALETTE, Plot, Series};
use kestrel::viz::report::{Animation, Block, Report, Table};
use kestrel::viz::video::{
    VideoOptions, VideoOutput, VideoWriter, ffmpeg_available, probe_frame_count,
};
use kestrel::{BBox, Track, TrackState};
use std::path::Path;

fn line_plot() -> Plot {
    Plot::Line(LinePlot {
        title: "Latency vs skip".into(),
        x_label: "skip".into(),
        y_label: "latency (ms)".into(),
        series: vec![
            Series {
                name: "look-back".into(),
                points: (0..10)
                    .map(|s| (s as f64, 20.0 / (s as f64 + 1.0)))
                    .collect(),
            },
            Series {
                name: "every frame".into(),
                points: (0..10).map(|s| (s as f64, 20.0)).collect(),
            },
        ],
        y_range: None,
    })
}

fn bar_chart() -> Plot {
    Plot::Bar(BarChart {
        title: "HOTA per sequence".into(),
        y_label: "HOTA (%)".into(),
        categories: vec!["MOT17-02".into(), "MOT17-04".into(), "MOT17-09".into()],
        series: vec![
            ("sort".into(), vec![40.0, 55.0, 47.5]),
            ("bytetrack".into(), vec![45.0, 60.0, 52.0]),
        ],
        y_range: Some((0.0, 100.0)),
    })
}

fn has_colour(img: &image::RgbImage, c: plotters::style::RGBColor) -> bool {
    img.pixels().any(|p| p.0 == [c.0, c.1, c.2])
}

#[test]
fn plots_render_to_png_of_the_requested_size_with_every_series() {
    for plot in [line_plot(), bar_chart()] {
        let png = plot.to_png(640, 400).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (640, 400));
        // Both series drawn in their palette colours, on a white background, with dark text/axes.
        assert!(has_colour(&img, PALETTE[0]) && has_colour(&img, PALETTE[1]));
        assert_eq!(img.get_pixel(2, 2).0, [255, 255, 255]);
        let dark = img.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
        assert!(dark > 500, "axes and labels missing ({dark} dark pixels)");
    }
}

#[test]
fn bar_heights_follow_the_values() {
    let plot = Plot::Bar(BarChart {
        title: "t".into(),
        y_label: "v".into(),
        categories: vec!["a".into(), "b".into()],
        series: vec![("s".into(), vec![25.0, 100.0])],
        y_range: Some((0.0, 100.0)),
    });
    let img = plot.to_image(400, 300).unwrap();
    // Height in pixels of the bar colour in the left and right halves.
    let column_height = |x0: u32, x1: u32| {
        let mut best = 0;
        for x in x0..x1 {
            let h = (0..300)
                .filter(|&y| img.get_pixel(x, y).0 == [PALETTE[0].0, PALETTE[0].1, PALETTE[0].2])
                .count();
            best = best.max(h);
        }
        best as f64
    };
    let (a, b) = (column_height(0, 200), column_height(200, 400));
    assert!(
        a > 10.0 && (b / a - 4.0).abs() < 0.15,
        "bar heights {a} and {b} should be 1:4"
    );
}

#[test]
fn svg_plots_are_documents_with_their_text() {
    let svg = line_plot().to_svg(500, 300).unwrap();
    assert!(svg.trim_start().starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    for text in [
        "Latency vs skip",
        "look-back",
        "every frame",
        "latency (ms)",
    ] {
        assert!(svg.contains(text), "{text} missing");
    }
    let bars = bar_chart().to_svg(500, 300).unwrap();
    assert!(bars.contains("MOT17-04") && bars.contains("bytetrack"));
    let bad = Plot::Bar(BarChart {
        categories: vec!["a".into()],
        series: vec![("s".into(), vec![1.0, 2.0])],
        ..match bar_chart() {
            Plot::Bar(b) => b,
            _ => unreachable!(),
        }
    });
    assert!(
        bad.to_svg(300, 200)
            .unwrap_err()
            .to_string()
            .contains("has 2 values for 1 categories")
    );
}

#[test]
fn plot_files_are_written() {
    let dir = common::temp_dir("viz-plot-files");
    line_plot().write_png(&dir.join("a.png"), 320, 240).unwrap();
    line_plot().write_svg(&dir.join("a.svg"), 320, 240).unwrap();
    let img = image::open(dir.join("a.png")).unwrap();
    assert_eq!((img.width(), img.height()), (320, 240));
    assert!(
        std::fs::read_to_string(dir.join("a.svg"))
            .unwrap()
            .contains("<svg")
    );
    assert!(
        line_plot()
            .write_png(&dir.join("missing/a.png"), 320, 240)
            .is_err()
    );
    // `write` picks the format from the extension.
    line_plot().write(&dir.join("b.svg"), 320, 240).unwrap();
    line_plot().write(&dir.join("b.png"), 320, 240).unwrap();
    assert!(
        std::fs::read_to_string(dir.join("b.svg"))
            .unwrap()
            .starts_with("<svg")
    );
    assert_eq!(&std::fs::read(dir.join("b.png")).unwrap()[1..4], b"PNG");
}

fn track(id: u64, b: BBox) -> Track {
    Track {
        id,
        bbox: b,
        score: 0.9,
        class: 0,
        state: TrackState::Tracked,
        age: 1,
        hits: 1,
        time_since_update: 0,
        det_index: None,
    }
}

#[test]
fn annotated_frames_show_boxes_labels_trails_and_overlay() {
    let cfg = SceneConfig {
        width: 320,
        height: 180,
        frames: 10,
        objects: 4,
        ..SceneConfig::default()
    };
    let scene = Scene::new(&cfg).unwrap();
    let mut ann = Annotator::for_width(8, 320);
    let mut last = None;
    for k in 0..cfg.frames {
        let mut img = scene.frame(k);
        let tracks: Vec<Track> = scene.gt(k).iter().map(|g| track(g.id, g.bbox)).collect();
        ann.annotate(
            &mut img,
            &tracks,
            &[format!("frame {}", k + 1), "latency 3.2 ms".into()],
        );
        last = Some((img, tracks));
    }
    let (img, tracks) = last.unwrap();
    img.save(common::temp_dir("viz-annotated").join("frame.png"))
        .unwrap();
    for t in &tracks {
        // The left edge of each box (away from labels and other boxes) is in the id's colour.
        let (x, y) = (
            t.bbox.x1.round() as u32,
            ((t.bbox.y1 + t.bbox.y2) / 2.0) as u32,
        );
        if x < 320
            && y < 180
            && tracks
                .iter()
                .all(|o| o.id == t.id || !(o.bbox.x1 - 3.0..o.bbox.x2 + 3.0).contains(&(x as f64)))
        {
            assert_eq!(
                *img.get_pixel(x, y),
                id_colour(t.id),
                "box edge of id {}",
                t.id
            );
        }
    }
    // The overlay panel darkens the top-left corner and carries white text.
    let white = (4..120)
        .flat_map(|x| (4..40).map(move |y| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c > 150))
        .count();
    assert!(white > 20, "overlay text missing");
}

#[test]
fn box_on_black_is_exact() {
    let mut img = image::RgbImage::new(30, 30);
    draw_box(
        &mut img,
        &BBox::new(5.0, 5.0, 25.0, 15.0),
        Rgb([0, 255, 0]),
        2,
    );
    assert_eq!(
        img.pixels().filter(|p| p.0 == [0, 255, 0]).count(),
        20 * 10 - 16 * 6
    );
}

fn frames(n: usize) -> Vec<image::RgbImage> {
    let cfg = SceneConfig {
        width: 161, // odd on purpose: the encoder pads to even sizes
        height: 91,
        frames: n as u32,
        objects: 2,
        ..SceneConfig::default()
    };
    let scene = Scene::new(&cfg).unwrap();
    (0..n as u32).map(|k| scene.frame(k)).collect()
}

#[test]
fn ffmpeg_video_has_the_right_frame_count() {
    if !ffmpeg_available(Path::new("ffmpeg")) || !ffmpeg_available(Path::new("ffprobe")) {
        common::skip("ffmpeg/ffprobe are not installed (CI installs ffmpeg)");
        return;
    }
    let dir = common::temp_dir("viz-video");
    let path = dir.join("clip.mp4");
    let imgs = frames(23);
    let mut w = VideoWriter::create(
        &path,
        161,
        91,
        &VideoOptions {
            fps: 25.0,
            ..VideoOptions::default()
        },
    )
    .unwrap();
    assert!(w.notice().is_none());
    for f in &imgs {
        w.write_frame(f).unwrap();
    }
    let out = w.finish().unwrap();
    assert_eq!(
        out,
        VideoOutput::Video {
            path: path.clone(),
            frames: 23
        }
    );
    assert_eq!(probe_frame_count(&path).unwrap(), 23);
    // Nothing but the video is left in the folder (the temporary file was renamed).
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    // A wrong-sized frame is an error naming the sizes, and an abandoned writer leaves nothing behind.
    let mut w =
        VideoWriter::create(&dir.join("bad.mp4"), 161, 91, &VideoOptions::default()).unwrap();
    let err = w
        .write_frame(&image::RgbImage::new(10, 10))
        .unwrap_err()
        .to_string();
    assert!(err.contains("10x10") && err.contains("161x91"), "{err}");
    drop(w);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
}

#[test]
fn without_ffmpeg_frames_are_written_as_png_with_a_notice() {
    let dir = common::temp_dir("viz-video-fallback");
    let path = dir.join("clip.mp4");
    let opts = VideoOptions {
        ffmpeg: dir.join("no-such-ffmpeg"),
        ..VideoOptions::default()
    };
    let mut w = VideoWriter::create(&path, 161, 91, &opts).unwrap();
    assert!(w.notice().unwrap().contains("PNG frames"));
    let imgs = frames(4);
    for f in &imgs {
        w.write_frame(f).unwrap();
    }
    let out = w.finish().unwrap();
    let frames_dir = dir.join("clip_frames");
    assert_eq!(
        out,
        VideoOutput::Frames {
            dir: frames_dir.clone(),
            frames: 4
        }
    );
    let files = kestrel::io::frames::list_images(&frames_dir).unwrap();
    assert_eq!(files.len(), 4);
    assert_eq!(files[0].file_name().unwrap(), "000001.png");
    assert_eq!(
        image::open(&files[2]).unwrap().to_rgb8().as_raw(),
        imgs[2].as_raw()
    );
    assert!(!path.exists());
}

/// Decodes standard base64 (the test's own, independent of the library's encoder).
fn unbase64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("bad base64 byte {c}"),
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::new();
    for chunk in bytes.chunks(4) {
        let mut n = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            n |= (val(c) as u32) << (18 - 6 * i);
        }
        for i in 0..chunk.len() - 1 {
            out.push((n >> (16 - 8 * i)) as u8);
        }
    }
    out
}

#[test]
fn report_is_self_contained_and_its_images_decode() {
    let png = line_plot().to_png(300, 200).unwrap();
    let anim = Animation::from_frames("preview", &frames(5), 10.0, 120, 80).unwrap();
    let mut r = Report::new("kestrel <demo>");
    r.push(Block::Heading("Results".into()))
        .push(Block::Paragraph("a & b".into()))
        .push(Block::Table(Table {
            caption: "sweep".into(),
            headers: vec!["mode".into(), "skip".into(), "latency (ms)".into()],
            rows: vec![
                vec!["look-back".into(), "0".into(), "20.30".into()],
                vec!["every-frame".into(), "0".into(), "20.31".into()],
            ],
            group_column: Some(0),
        }))
        .push(Block::Svg {
            caption: "svg plot".into(),
            svg: line_plot().to_svg(300, 200).unwrap(),
        })
        .push(Block::Png {
            caption: "png plot".into(),
            bytes: png.clone(),
        })
        .push(Block::Animation(anim))
        .push(Block::Links(vec![(
            "raw JSON".into(),
            "results.json".into(),
        )]))
        .push(Block::Code("cargo run --release -- demo".into()));
    let html = r.to_html();
    assert!(
        html.contains("<title>kestrel &lt;demo&gt;</title>") && html.contains("<p>a &amp; b</p>")
    );
    assert!(html.contains("<tr class=\"group\">") && html.contains("<td class=\"num\">20.31</td>"));
    assert!(html.contains("<svg") && html.contains("href=\"results.json\""));
    // No external resources: every src is a data: URL.
    for part in html.split("src=\"").skip(1) {
        assert!(
            part.starts_with("data:image/"),
            "external resource: {}",
            &part[..40.min(part.len())]
        );
    }
    // The inlined PNG decodes to the plot.
    let b64 = html
        .split("data:image/png;base64,")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap();
    assert_eq!(unbase64(b64), png);
    // The animation's five JPEG frames are in its JSON list and decode at the scaled size.
    let json = html
        .split("<script type=\"application/json\">")
        .nth(1)
        .unwrap()
        .split("</script>")
        .next()
        .unwrap();
    let list: Vec<String> = serde_json::from_str(json).unwrap();
    assert_eq!(list.len(), 5);
    let f = image::load_from_memory(&unbase64(&list[4])).unwrap();
    assert_eq!((f.width(), f.height()), (120, 67));
    let dir = common::temp_dir("viz-report");
    r.write(&dir.join("report.html")).unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.join("report.html")).unwrap(),
        html
    );
}
