//! Shared by the Car Racing experiment examples: KEY=VALUE arguments, the
//! per-minute return row and the score line of a snapshot.

use dcoach_agent::pixel_desk::mean_std;
use std::collections::HashMap;

/// The command line's KEY=VALUE words.
pub struct Args(pub HashMap<String, String>);

impl Args {
    /// Reads `std::env::args()` and prints what it read.
    pub fn from_env() -> Self {
        let a = Args(
            std::env::args()
                .skip(1)
                .filter_map(|s| {
                    s.split_once('=')
                        .map(|(k, v)| (k.to_string(), v.to_string()))
                })
                .collect(),
        );
        println!("settings: {:?}", a.0);
        a
    }

    /// The value of `k`, or `d`.
    pub fn get(&self, k: &str, d: &str) -> String {
        self.0.get(k).cloned().unwrap_or_else(|| d.to_string())
    }

    /// The number `k`, or `d`.
    pub fn num(&self, k: &str, d: f64) -> f64 {
        self.0
            .get(k)
            .map(|v| v.parse().expect("a number"))
            .unwrap_or(d)
    }

    /// The comma-separated numbers `k`, or those of `d`.
    pub fn list(&self, k: &str, d: &str) -> Vec<f64> {
        self.get(k, d)
            .split(',')
            .map(|v| v.parse().expect("a number"))
            .collect()
    }
}

/// Runs `f` on a thread with a stack large enough for the boxed learners.
pub fn on_big_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(512 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

/// Files an episode that ended at tick `t` (rate `rate` Hz) under its minute.
pub fn push_episode(per_min: &mut [Vec<f64>], t: u64, rate: f64, ret: f64) {
    let m = ((t + 1) as f64 / rate / 60.0).ceil() as usize;
    let last = per_min.len();
    per_min[m.clamp(1, last) - 1].push(ret);
}

/// Mean return of the episodes that ended in each minute ("-": none).
pub fn per_minute_row(per_min: &[Vec<f64>]) -> String {
    per_min
        .iter()
        .map(|v| {
            if v.is_empty() {
                "-".into()
            } else {
                format!("{:.0}", v.iter().sum::<f64>() / v.len() as f64)
            }
        })
        .collect::<Vec<String>>()
        .join(" ")
}

/// "mean ± s.d. over N tracks, n ≥ 900" of teacher-free scores; also returns the mean.
pub fn score_line(scores: &[f64]) -> (String, f64) {
    let (m, sd) = mean_std(scores);
    let n900 = scores.iter().filter(|v| **v >= 900.0).count();
    (
        format!(
            "{m:.1} ± {sd:.1} over {} tracks, {n900} ≥ 900",
            scores.len()
        ),
        m,
    )
}
