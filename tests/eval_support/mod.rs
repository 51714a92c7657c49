//! Helpers of the eval integration tests: comparing kestrel's JSON with TrackEval's value for value.
#![allow(dead_code)]

use serde_json::Value;

/// Compares `ours` with `reference` (TrackEval): same keys, integers exact, floats within `tol`, null = NaN.
/// Returns the number of numbers compared; panics naming the first difference.
pub fn compare(path: &str, ours: &Value, reference: &Value, tol: f64) -> usize {
    match (ours, reference) {
        (Value::Object(a), Value::Object(b)) => {
            let mut ka: Vec<&String> = a.keys().collect();
            let mut kb: Vec<&String> = b.keys().collect();
            ka.sort();
            kb.sort();
            assert_eq!(ka, kb, "{path}: different fields");
            b.iter()
                .map(|(k, v)| compare(&format!("{path}.{k}"), &a[k], v, tol))
                .sum()
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{path}: different lengths");
            a.iter()
                .zip(b)
                .enumerate()
                .map(|(i, (x, y))| compare(&format!("{path}[{i}]"), x, y, tol))
                .sum()
        }
        (Value::Number(x), Value::Number(y)) => {
            if y.is_i64() || y.is_u64() {
                assert_eq!(
                    x.as_f64().unwrap(),
                    y.as_f64().unwrap(),
                    "{path}: count differs"
                );
                assert!(
                    x.is_i64() || x.is_u64() || x.as_f64().unwrap().fract() == 0.0,
                    "{path}: not an integer"
                );
            } else {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                assert!(
                    (x - y).abs() <= tol,
                    "{path}: {x} vs TrackEval {y} (diff {:e})",
                    (x - y).abs()
                );
            }
            1
        }
        (Value::Null, Value::Null) => 1,
        (Value::Number(x), Value::Null) => {
            assert!(x.as_f64().unwrap().is_nan(), "{path}: {x} vs TrackEval NaN");
            1
        }
        (a, b) => panic!("{path}: {a} vs TrackEval {b}"),
    }
}

/// The sequence names of a reference JSON, in its order.
pub fn sequences(reference: &Value) -> Vec<String> {
    reference["sequences"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect()
}
