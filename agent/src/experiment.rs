//! Experiments over seeds: run desk sessions on all cores and reduce them to
//! the paper's learning curves (mean return per minute).

use crate::desk::{self, DeskOptions, DeskResult};
use crate::runtime::EpisodeRecord;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Mean return of the episodes that *ended* (not cut by the run's end) in
/// each minute `m` = 1..=minutes, i.e. with end time in (m-1, m] minutes;
/// `None` for a minute in which no episode ended.
pub fn minute_means(episodes: &[EpisodeRecord], minutes: usize) -> Vec<Option<f64>> {
    let mut sum = vec![0.0; minutes];
    let mut n = vec![0usize; minutes];
    for e in episodes.iter().filter(|e| e.end.is_some()) {
        let m = (e.end_minute.ceil() as usize).clamp(1, minutes);
        sum[m - 1] += e.ret;
        n[m - 1] += 1;
    }
    sum.iter()
        .zip(&n)
        .map(|(s, c)| if *c > 0 { Some(s / *c as f64) } else { None })
        .collect()
}

/// The minute after which every finished episode returned at least
/// `threshold`: the end time of the last finished episode below it (0 if
/// none); `None` if the last finished episode is itself below it.
pub fn settle_minute(episodes: &[EpisodeRecord], threshold: f64) -> Option<f64> {
    let done: Vec<&EpisodeRecord> = episodes.iter().filter(|e| e.end.is_some()).collect();
    let last = done.last()?;
    if last.ret < threshold {
        return None;
    }
    Some(
        done.iter()
            .filter(|e| e.ret < threshold)
            .map(|e| e.end_minute)
            .fold(0.0, f64::max),
    )
}

/// Runs `base` once per seed on `threads` worker threads; results in seed order.
pub fn run_seeds(
    base: &DeskOptions,
    seeds: &[u64],
    threads: usize,
) -> Result<Vec<DeskResult>, String> {
    run_seeds_with(base, seeds, threads, &|_| {})
}

/// [`run_seeds`], calling `done(n)` as the `n`-th run finishes (from the
/// worker that ran it: a progress bar).
pub fn run_seeds_with(
    base: &DeskOptions,
    seeds: &[u64],
    threads: usize,
    done: &(dyn Fn(usize) + Sync),
) -> Result<Vec<DeskResult>, String> {
    let finished = AtomicUsize::new(0);
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<Result<DeskResult, String>>>> =
        Mutex::new((0..seeds.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= seeds.len() {
                    break;
                }
                let mut o = base.clone();
                o.run.seed = seeds[i];
                o.run.print_episodes = false;
                o.run.summary = None;
                o.run.save = None;
                let r = desk::run(&o);
                out.lock().unwrap()[i] = Some(r);
                done(finished.fetch_add(1, Ordering::AcqRel) + 1);
            });
        }
    });
    out.into_inner()
        .unwrap()
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("a worker did not finish".into())))
        .collect()
}

/// Mean over runs of the per-minute means (minutes without data skipped per run).
pub fn curve(results: &[DeskResult], minutes: usize) -> Vec<f64> {
    let per: Vec<Vec<Option<f64>>> = results
        .iter()
        .map(|r| minute_means(&r.report.episodes, minutes))
        .collect();
    (0..minutes)
        .map(|m| {
            let v: Vec<f64> = per.iter().filter_map(|p| p[m]).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        })
        .collect()
}

/// Median of `v` (NaN when empty); `None` entries count as +infinity.
pub fn median(v: &[Option<f64>]) -> f64 {
    let mut x: Vec<f64> = v.iter().map(|o| o.unwrap_or(f64::INFINITY)).collect();
    if x.is_empty() {
        return f64::NAN;
    }
    x.sort_by(|a, b| a.total_cmp(b));
    let n = x.len();
    if n % 2 == 1 {
        x[n / 2]
    } else {
        (x[n / 2 - 1] + x[n / 2]) / 2.0
    }
}

/// Mean of `value(e)` over the episodes that ended in each minute `m` =
/// 1..=minutes (end time in (m-1, m]); `None` for a minute without an end.
pub fn minute_means_by(
    episodes: &[EpisodeRecord],
    minutes: usize,
    value: impl Fn(&EpisodeRecord) -> f64,
) -> Vec<Option<f64>> {
    let mut sum = vec![0.0; minutes];
    let mut n = vec![0usize; minutes];
    for e in episodes.iter().filter(|e| e.end.is_some()) {
        let m = (e.end_minute.ceil() as usize).clamp(1, minutes);
        sum[m - 1] += value(e);
        n[m - 1] += 1;
    }
    sum.iter()
        .zip(&n)
        .map(|(s, c)| if *c > 0 { Some(s / *c as f64) } else { None })
        .collect()
}

/// Mean track fraction (Duckie: `EpisodeRecord::progress`, in [0, 1]) of the
/// episodes that ended in each minute.
pub fn minute_track_fraction(episodes: &[EpisodeRecord], minutes: usize) -> Vec<Option<f64>> {
    minute_means_by(episodes, minutes, |e| e.progress.max(0.0))
}

/// The first minute whose value is at least `threshold` (1-based), if any.
pub fn first_minute_reaching(curve: &[Option<f64>], threshold: f64) -> Option<usize> {
    curve
        .iter()
        .position(|v| v.is_some_and(|v| v >= threshold))
        .map(|i| i + 1)
}

/// Per minute, the median over runs of each run's per-minute value (runs
/// without an episode ending in that minute are left out; NaN if none).
pub fn median_curve(per_run: &[Vec<Option<f64>>], minutes: usize) -> Vec<f64> {
    (0..minutes)
        .map(|m| {
            let v: Vec<Option<f64>> = per_run.iter().filter_map(|p| p[m].map(Some)).collect();
            median(&v)
        })
        .collect()
}

/// A run's curve of the policy alone, from its summary: (minute, mean
/// result) per scored point, in order.
pub fn alone_curve(r: &DeskResult) -> Vec<(f64, f64)> {
    r.summary["alone"]["curve"]
        .as_array()
        .map(|c| {
            c.iter()
                .filter(|p| p["error"].is_null())
                .filter_map(|p| Some((p["minute"].as_f64()?, p["mean"].as_f64()?)))
                .collect()
        })
        .unwrap_or_default()
}

/// The first scored minute at which a curve alone reaches `threshold`.
pub fn first_alone_reaching(curve: &[(f64, f64)], threshold: f64) -> Option<f64> {
    curve.iter().find(|p| p.1 >= threshold).map(|p| p.0)
}

/// Per scored minute, the median over runs of their curves alone (runs
/// share the schedule; a minute some runs lack takes the median of the
/// others).
pub fn median_alone(curves: &[Vec<(f64, f64)>]) -> Vec<(f64, f64)> {
    let mut minutes: Vec<f64> = curves.iter().flatten().map(|p| p.0).collect();
    minutes.sort_by(|a, b| a.total_cmp(b));
    minutes.dedup();
    minutes
        .into_iter()
        .map(|m| {
            let v: Vec<Option<f64>> = curves
                .iter()
                .filter_map(|c| c.iter().find(|p| p.0 == m).map(|p| Some(p.1)))
                .collect();
            (m, median(&v))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_curve_alone_is_taken_per_minute_and_the_first_minute_is_found() {
        let a = vec![(0.0, 0.0), (1.0, 50.0), (2.0, 95.0)];
        let b = vec![(0.0, 10.0), (1.0, 92.0), (2.0, 99.0)];
        let c = vec![(0.0, 0.0), (1.0, 20.0)];
        let m = median_alone(&[a.clone(), b, c]);
        assert_eq!(m, [(0.0, 0.0), (1.0, 50.0), (2.0, 97.0)]);
        assert_eq!(first_alone_reaching(&a, 90.0), Some(2.0));
        assert_eq!(first_alone_reaching(&a, 99.0), None);
    }
    use dcoach_hw::EpisodeEnd;

    fn ep(ret: f64, m: f64, end: Option<EpisodeEnd>) -> EpisodeRecord {
        EpisodeRecord {
            index: 0,
            ret,
            steps: 0,
            corrections: 0,
            end_minute: m,
            end,
            progress: -1.0,
        }
    }

    #[test]
    fn minute_bins_and_settling() {
        let f = Some(EpisodeEnd::Failed);
        let t = Some(EpisodeEnd::TimeLimit);
        let e = [
            ep(10.0, 0.5, f),
            ep(30.0, 0.9, f),
            ep(500.0, 1.5, t),
            ep(100.0, 1.7, f),
            ep(500.0, 2.0, t),
            ep(7.0, 2.1, None),
        ];
        let m = minute_means(&e, 3);
        assert_eq!(m, vec![Some(20.0), Some(1100.0 / 3.0), None]);
        assert_eq!(settle_minute(&e, 475.0), Some(1.7));
        assert_eq!(settle_minute(&e[..4], 475.0), None);
        assert_eq!(median(&[Some(1.0), None, Some(3.0)]), 3.0);
    }

    #[test]
    fn track_fraction_curves() {
        let f = Some(EpisodeEnd::Failed);
        let c = Some(EpisodeEnd::Completed);
        let mut e = [
            ep(0.0, 0.5, f),
            ep(0.0, 0.8, f),
            ep(0.0, 1.5, c),
            ep(0.0, 2.5, c),
        ];
        for (x, p) in e.iter_mut().zip([0.2, 0.4, 1.0, 0.9]) {
            x.progress = p;
        }
        let m = minute_track_fraction(&e, 4);
        assert!((m[0].unwrap() - 0.3).abs() < 1e-12);
        assert_eq!(&m[1..], &[Some(1.0), Some(0.9), None]);
        assert_eq!(first_minute_reaching(&m, 0.9), Some(2));
        assert_eq!(first_minute_reaching(&m, 1.1), None);
        let med = median_curve(&[m.clone(), vec![Some(0.5), None, Some(0.7), None]], 4);
        assert!(
            (med[0] - 0.4).abs() < 1e-12
                && med[1] == 1.0
                && (med[2] - 0.8).abs() < 1e-12
                && med[3].is_nan()
        );
    }
}
