//! Output of a multi-sequence evaluation: TrackEval-like tables and the reference JSON layout.

use super::{MetricSet, MotMetrics, mean};
use serde_json::{Map, Value};
use std::fmt::Write;

/// `{"sequences": {SEQ: {...}}, "COMBINED": {...}}` as in `shared/data/reference/trackeval/*.json`.
pub fn results_json(seqs: &[(String, MotMetrics)], combined: &MotMetrics) -> Value {
    let mut s = Map::new();
    for (name, m) in seqs {
        s.insert(name.clone(), m.to_json());
    }
    let mut out = Map::new();
    out.insert("sequences".into(), Value::Object(s));
    out.insert("COMBINED".into(), combined.to_json());
    Value::Object(out)
}

fn pct(v: f64) -> String {
    format!("{:.3}", 100.0 * v)
}

fn row(out: &mut String, first: &str, vals: &[String]) {
    let _ = write!(out, "{first:<35}");
    if first.len() >= 35 {
        out.push(' ');
    }
    for v in vals {
        let _ = write!(out, "{v:<10}");
    }
    out.push('\n');
}

/// Tables like TrackEval's printout: one block per metric family, one row per sequence (sorted by name)
/// and `COMBINED`; fractions as percentages with 3 decimals, counts as integers.
pub fn table(
    title: &str,
    seqs: &[(String, MotMetrics)],
    combined: &MotMetrics,
    metrics: MetricSet,
) -> String {
    let mut sorted: Vec<&(String, MotMetrics)> = seqs.iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    let mut out = String::new();
    type Fam = (
        &'static str,
        &'static [&'static str],
        fn(&MotMetrics) -> Option<Vec<String>>,
    );
    let families: [Fam; 4] = [
        (
            "HOTA",
            &[
                "HOTA",
                "DetA",
                "AssA",
                "DetRe",
                "DetPr",
                "AssRe",
                "AssPr",
                "LocA",
                "OWTA",
                "HOTA(0)",
                "LocA(0)",
                "HOTALocA(0)",
            ],
            |m| {
                m.hota.as_ref().map(|h| {
                    let mut v: Vec<String> = [
                        &h.hota, &h.det_a, &h.ass_a, &h.det_re, &h.det_pr, &h.ass_re, &h.ass_pr,
                        &h.loc_a, &h.owta,
                    ]
                    .iter()
                    .map(|a| pct(mean(&a[..])))
                    .collect();
                    v.extend([pct(h.hota0), pct(h.loca0), pct(h.hotaloca0)]);
                    v
                })
            },
        ),
        (
            "CLEAR",
            &[
                "MOTA", "MOTP", "MODA", "CLR_Re", "CLR_Pr", "MTR", "PTR", "MLR", "sMOTA", "CLR_TP",
                "CLR_FN", "CLR_FP", "IDSW", "MT", "PT", "ML", "Frag",
            ],
            |m| {
                m.clear.as_ref().map(|c| {
                    let mut v: Vec<String> = [
                        c.mota, c.motp, c.moda, c.clr_re, c.clr_pr, c.mtr, c.ptr, c.mlr, c.smota,
                    ]
                    .map(pct)
                    .to_vec();
                    v.extend(
                        [c.clr_tp, c.clr_fn, c.clr_fp, c.idsw, c.mt, c.pt, c.ml]
                            .map(|x| x.to_string()),
                    );
                    v.push(format!("{}", c.frag as i64));
                    v
                })
            },
        ),
        (
            "Identity",
            &["IDF1", "IDR", "IDP", "IDTP", "IDFN", "IDFP"],
            |m| {
                m.identity.as_ref().map(|i| {
                    vec![
                        pct(i.idf1),
                        pct(i.idr),
                        pct(i.idp),
                        i.idtp.to_string(),
                        i.idfn.to_string(),
                        i.idfp.to_string(),
                    ]
                })
            },
        ),
        ("Count", &["Dets", "GT_Dets", "IDs", "GT_IDs"], |m| {
            let c = &m.count;
            Some(vec![
                c.dets.to_string(),
                c.gt_dets.to_string(),
                c.ids.to_string(),
                c.gt_ids.to_string(),
            ])
        }),
    ];
    for (name, fields, get) in families {
        let wanted = match name {
            "HOTA" => metrics.hota,
            "CLEAR" => metrics.clear,
            "Identity" => metrics.identity,
            _ => true,
        };
        if !wanted || get(combined).is_none() {
            continue;
        }
        let header: Vec<String> = fields.iter().map(|s| s.to_string()).collect();
        row(&mut out, &format!("{name}: {title}"), &header);
        for (seq, m) in &sorted {
            if let Some(v) = get(m) {
                row(&mut out, seq, &v);
            }
        }
        row(&mut out, "COMBINED", &get(combined).unwrap());
        out.push('\n');
    }
    out
}
