//! The MOT reader accepts what TrackEval's reader (`_BaseDataset._load_simple_text_file`: csv.Sniffer
//! delimiter detection, skipinitialspace, one trailing empty field dropped) accepts, and reads the same
//! values: TrackEval 1.3.0 is run on the same files in the test (`KESTREL_PYTHON`, set up by `.ci/run`).

use crate::common;

use kestrel::io::mot::read_rows;
use std::process::Command;

const SCRIPT: &str = r#"
import json, sys
from trackeval.datasets._base_dataset import _BaseDataset
out = []
for f in sys.argv[1:]:
    data, _ = _BaseDataset._load_simple_text_file(f, is_zipped=False)
    # repr() strings: parsed on the Rust side with its correctly rounded parser (serde_json's default
    # float parsing may be off by an ulp).
    rows = [[repr(float(v)) for v in r] for t in sorted(data, key=int) for r in data[t]]
    out.append(rows)
print(json.dumps(out))
"#;

#[test]
fn same_rows_as_trackeval() {
    let Some(python) = common::python() else {
        return;
    };
    let dir = common::temp_dir("io_trackeval_crosscheck");
    let variants = [
        (
            "plain.txt",
            "1,1,10,20,30,40,1,-1,-1,-1\n2,1,11.5,20.25,30,40,0.5,-1,-1,-1\n",
        ),
        (
            "trailing_comma.txt",
            "1,1,10,20,30,40,1,-1,-1,-1,\n2,1,11.5,20.25,30,40,0.5,-1,-1,-1,\n",
        ),
        (
            "spaces_after_commas.txt",
            "1, 1, 10, 20, 30, 40, 1, -1, -1, -1\n2, 1, 11.5, 20.25, 30, 40, 0.5, -1, -1, -1\n",
        ),
        (
            "space_separated.txt",
            "1 1 10 20 30 40 1 -1 -1 -1\n2 1 11.5 20.25 30 40 0.5 -1 -1 -1\n",
        ),
        (
            "tab_separated.txt",
            "1\t1\t10\t20\t30\t40\t1\t-1\t-1\t-1\n2\t1\t11.5\t20.25\t30\t40\t0.5\t-1\t-1\t-1\n",
        ),
        (
            "crlf_nine_columns.txt",
            "1,3,912,484,97,109,0,7,1\r\n2,3,912,484,97,109,1,1,0.5\r\n",
        ),
    ];
    let mut paths = Vec::new();
    for (name, text) in variants {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        paths.push(p);
    }
    // Real files: a ground truth (9 columns) and a float32-printed tracker output (10 columns).
    if let Some(data) = common::data_dir() {
        paths.push(data.join("MOT17/train/MOT17-05-FRCNN/gt/gt.txt"));
        paths.push(data.join("reference/trackers/MOT17-train/Lif_T/MOT17-05-DPM.txt"));
        paths.push(data.join("MOT17/mini/MOT17-05-FRCNN/det/det.txt"));
    }
    let out = Command::new(&python)
        .arg("-c")
        .arg(SCRIPT)
        .args(&paths)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: Vec<Vec<Vec<String>>> = serde_json::from_slice(&out.stdout).unwrap();
    let theirs: Vec<Vec<Vec<f64>>> = theirs
        .iter()
        .map(|f| {
            f.iter()
                .map(|r| r.iter().map(|v| v.parse().unwrap()).collect())
                .collect()
        })
        .collect();
    for (p, rows_te) in paths.iter().zip(&theirs) {
        let mut ours = read_rows(p).unwrap();
        // TrackEval groups rows by frame, keeping file order within a frame.
        ours.sort_by_key(|r| r.frame);
        assert_eq!(ours.len(), rows_te.len(), "{}", p.display());
        for (r, t) in ours.iter().zip(rows_te) {
            let [l, top, w, h] = r.bbox.tlwh();
            let exact = [r.frame as f64, r.id as f64, l, top, r.conf];
            assert_eq!(exact, [t[0], t[1], t[2], t[3], t[6]], "{}", p.display());
            // Width and height are re-derived from the corners (x2 = left + width, as TrackEval's IoU).
            assert!(
                (w - t[4]).abs() <= 1e-9 * t[4].abs().max(1.0)
                    && (h - t[5]).abs() <= 1e-9 * t[5].abs().max(1.0)
            );
            if t.len() == 9 {
                assert_eq!(
                    (r.class as f64, r.visibility),
                    (t[7], t[8]),
                    "{}",
                    p.display()
                );
            }
        }
    }
}
