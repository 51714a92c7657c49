//! TrackEval's Count metric: how many boxes and ids each side has after preprocessing.

use super::EvalSeq;
use serde_json::{Map, Value, json};

/// Counts after preprocessing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Count {
    /// Tracker boxes.
    pub dets: i64,
    /// Ground-truth boxes.
    pub gt_dets: i64,
    /// Tracker ids.
    pub ids: i64,
    /// Ground-truth ids.
    pub gt_ids: i64,
    /// Frames of the sequence (TrackEval reports it per sequence only, not when combined).
    pub frames: Option<i64>,
}

impl Count {
    /// Sums over sequences (`frames` is dropped, as in TrackEval).
    pub fn combine<'a>(seqs: impl Iterator<Item = &'a Count>) -> Count {
        let mut c = Count {
            dets: 0,
            gt_dets: 0,
            ids: 0,
            gt_ids: 0,
            frames: None,
        };
        for s in seqs {
            c.dets += s.dets;
            c.gt_dets += s.gt_dets;
            c.ids += s.ids;
            c.gt_ids += s.gt_ids;
        }
        c
    }

    /// TrackEval's fields as JSON.
    pub fn to_json(&self) -> Value {
        let mut m = Map::new();
        m.insert("Dets".into(), json!(self.dets));
        m.insert("GT_Dets".into(), json!(self.gt_dets));
        m.insert("IDs".into(), json!(self.ids));
        m.insert("GT_IDs".into(), json!(self.gt_ids));
        if let Some(f) = self.frames {
            m.insert("Frames".into(), json!(f));
        }
        Value::Object(m)
    }
}

/// Counts of one preprocessed sequence.
pub fn eval_sequence(data: &EvalSeq) -> Count {
    Count {
        dets: data.num_tracker_dets as i64,
        gt_dets: data.num_gt_dets as i64,
        ids: data.num_tracker_ids as i64,
        gt_ids: data.num_gt_ids as i64,
        frames: Some(data.num_timesteps as i64),
    }
}
