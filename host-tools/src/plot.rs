//! `dcoach plot LOG --out curve.png`: the learning curve as the paper plots
//! it (return or track % per taught episode, the policy scored without the
//! teacher during the run, and corrections per minute, against minutes of
//! teaching, under a line naming the run), drawn straight into a PNG (no font or plotting
//! dependencies: a built-in 3x5 pixel font).

use clap::Args as ClapArgs;
use dcoach_agent::session_log::{flags, LogEntry, SessionLog};
use std::path::{Path, PathBuf};

/// Arguments of `dcoach plot`.
#[derive(ClapArgs)]
pub struct Args {
    /// A session log directory (its newest session) or one segment file; or
    /// a desk run's folder or its summary.json (then each episode's
    /// corrections count in the minute it ended).
    log: PathBuf,
    /// Output PNG.
    #[arg(long, short)]
    out: PathBuf,
    /// Top panel: "return", "progress" (track %) or "auto" (progress when the world reports it).
    #[arg(long, default_value = "auto")]
    metric: String,
    /// Image width, pixels.
    #[arg(long, default_value_t = 960)]
    width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 640)]
    height: u32,
}

const FONT: &[(char, [&str; 5])] = &[
    ('0', ["###", "#.#", "#.#", "#.#", "###"]),
    ('1', [".#.", "##.", ".#.", ".#.", "###"]),
    ('2', ["###", "..#", "###", "#..", "###"]),
    ('3', ["###", "..#", ".##", "..#", "###"]),
    ('4', ["#.#", "#.#", "###", "..#", "..#"]),
    ('5', ["###", "#..", "###", "..#", "###"]),
    ('6', ["###", "#..", "###", "#.#", "###"]),
    ('7', ["###", "..#", ".#.", ".#.", ".#."]),
    ('8', ["###", "#.#", "###", "#.#", "###"]),
    ('9', ["###", "#.#", "###", "..#", "###"]),
    ('.', ["...", "...", "...", "...", ".#."]),
    ('-', ["...", "...", "###", "...", "..."]),
    ('%', ["#.#", "..#", ".#.", "#..", "#.#"]),
    ('/', ["..#", "..#", ".#.", "#..", "#.."]),
    (' ', ["...", "...", "...", "...", "..."]),
    (':', ["...", ".#.", "...", ".#.", "..."]),
    ('A', [".#.", "#.#", "###", "#.#", "#.#"]),
    ('B', ["##.", "#.#", "##.", "#.#", "##."]),
    ('C', [".##", "#..", "#..", "#..", ".##"]),
    ('D', ["##.", "#.#", "#.#", "#.#", "##."]),
    ('E', ["###", "#..", "##.", "#..", "###"]),
    ('F', ["###", "#..", "##.", "#..", "#.."]),
    ('G', [".##", "#..", "#.#", "#.#", ".##"]),
    ('H', ["#.#", "#.#", "###", "#.#", "#.#"]),
    ('I', ["###", ".#.", ".#.", ".#.", "###"]),
    ('J', ["..#", "..#", "..#", "#.#", ".#."]),
    ('K', ["#.#", "#.#", "##.", "#.#", "#.#"]),
    ('L', ["#..", "#..", "#..", "#..", "###"]),
    ('M', ["#.#", "###", "###", "#.#", "#.#"]),
    ('N', ["##.", "#.#", "#.#", "#.#", "#.#"]),
    ('O', [".#.", "#.#", "#.#", "#.#", ".#."]),
    ('P', ["##.", "#.#", "##.", "#..", "#.."]),
    ('Q', [".#.", "#.#", "#.#", "##.", ".##"]),
    ('R', ["##.", "#.#", "##.", "#.#", "#.#"]),
    ('S', [".##", "#..", ".#.", "..#", "##."]),
    ('T', ["###", ".#.", ".#.", ".#.", ".#."]),
    ('U', ["#.#", "#.#", "#.#", "#.#", "###"]),
    ('V', ["#.#", "#.#", "#.#", "#.#", ".#."]),
    ('W', ["#.#", "#.#", "###", "###", "#.#"]),
    ('X', ["#.#", "#.#", ".#.", "#.#", "#.#"]),
    ('Y', ["#.#", "#.#", ".#.", ".#.", ".#."]),
    ('Z', ["###", "..#", ".#.", "#..", "###"]),
    (',', ["...", "...", "...", ".#.", "#.."]),
    ('=', ["...", "###", "...", "###", "..."]),
    ('_', ["...", "...", "...", "...", "###"]),
    ('+', ["...", ".#.", "###", ".#.", "..."]),
    ('(', [".#.", "#..", "#..", "#..", ".#."]),
    (')', [".#.", "..#", "..#", "..#", ".#."]),
];

struct Canvas {
    w: u32,
    h: u32,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: u32, h: u32) -> Self {
        Canvas {
            w,
            h,
            px: vec![255; (w * h * 3) as usize],
        }
    }
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.w && (y as u32) < self.h {
            let i = ((y as u32 * self.w + x as u32) * 3) as usize;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }
    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: [u8; 3]) {
        for y in y0.min(y1)..=y0.max(y1) {
            for x in x0.min(x1)..=x0.max(x1) {
                self.set(x, y, c);
            }
        }
    }
    fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3], thick: i64) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as i64).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (
                (x0 + (x1 - x0) * t).round() as i64,
                (y0 + (y1 - y0) * t).round() as i64,
            );
            self.rect(
                x - thick / 2,
                y - thick / 2,
                x + (thick - 1) / 2,
                y + (thick - 1) / 2,
                c,
            );
        }
    }
    fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: [u8; 3]) {
        for (k, ch) in s.to_uppercase().chars().enumerate() {
            let Some((_, g)) = FONT.iter().find(|(f, _)| *f == ch) else {
                continue;
            };
            for (r, row) in g.iter().enumerate() {
                for (q, b) in row.bytes().enumerate() {
                    if b == b'#' {
                        let (px, py) =
                            (x + (k as i64 * 4 + q as i64) * scale, y + r as i64 * scale);
                        self.rect(px, py, px + scale - 1, py + scale - 1, c);
                    }
                }
            }
        }
    }
    fn text_width(s: &str, scale: i64) -> i64 {
        s.chars().count() as i64 * 4 * scale
    }
}

fn nice_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

fn fmt_tick(v: f64, step: f64) -> String {
    if step >= 1.0 {
        format!("{v:.0}")
    } else if step >= 0.1 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// One series of a panel: points, colour, and its name in the legend.
pub struct Line<'a> {
    /// (minute, value) points.
    pub pts: &'a [(f64, f64)],
    /// RGB colour.
    pub color: [u8; 3],
    /// Name in the legend ("" for none).
    pub name: &'a str,
}

/// Colour of the taught episodes.
pub const TAUGHT: [u8; 3] = [150, 180, 230];
/// Colour of the policy alone.
pub const ALONE: [u8; 3] = [200, 40, 40];
/// Colour of the corrections.
pub const CORRECTIONS: [u8; 3] = [220, 110, 30];

/// A figure of `w` x `h` pixels: the heading line, the top panel (`title`,
/// lines) and the bottom panel (`bottom_title`, bars) over `minutes`, both
/// against minutes of teaching, written to `out` as a PNG.
#[allow(clippy::too_many_arguments)]
pub fn figure(
    out: &Path,
    (w, h): (u32, u32),
    heading: &str,
    minutes: f64,
    title: &str,
    top: &[Line<'_>],
    bottom_title: &str,
    bottom: &[Line<'_>],
) -> Result<(), String> {
    let (w, h) = (w.max(320), h.max(240));
    let mut c = Canvas::new(w, h);
    c.text(10, 8, &heading.replace(", ", "   "), 2, [0, 0, 0]);
    let (head, ph) = (24, (h as i64 - 54) / 2);
    panel(&mut c, head, ph, title, minutes, top, false);
    panel(&mut c, head + ph, ph, bottom_title, minutes, bottom, true);
    let lab = "minutes of teaching";
    c.text(
        w as i64 / 2 - Canvas::text_width(lab, 2) / 2,
        h as i64 - 22,
        lab,
        2,
        [0, 0, 0],
    );
    let f = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc
        .write_header()
        .map_err(|e| format!("{}: {e}", out.display()))?;
    wr.write_image_data(&c.px)
        .map_err(|e| format!("{}: {e}", out.display()))
}

/// One panel: axes, ticks, title, legend and the series (points joined by
/// lines, or bars).
fn panel(
    c: &mut Canvas,
    top: i64,
    height: i64,
    title: &str,
    xmax: f64,
    lines: &[Line<'_>],
    bars: bool,
) {
    let (left, right) = (70i64, c.w as i64 - 20);
    let (y0, y1) = (top + 24, top + height - 30);
    let all = || lines.iter().flat_map(|l| l.pts.iter());
    let ymin = all().map(|p| p.1).fold(0.0f64, f64::min);
    let mut ymax = all().map(|p| p.1).fold(f64::MIN, f64::max);
    if ymax.is_nan() || ymax <= ymin {
        ymax = ymin + 1.0;
    }
    let xmax = if xmax > 0.0 { xmax } else { 1.0 };
    let sx = |x: f64| left as f64 + x / xmax * (right - left) as f64;
    let sy = |y: f64| y1 as f64 - (y - ymin) / (ymax - ymin) * (y1 - y0) as f64;
    let grey = [200, 200, 200];
    let black = [0, 0, 0];
    let ys = nice_step(ymax - ymin);
    let mut v = (ymin / ys).ceil() * ys;
    while v <= ymax + 1e-9 {
        let y = sy(v) as i64;
        c.rect(left, y, right, y, grey);
        let label = fmt_tick(v, ys);
        c.text(
            left - 6 - Canvas::text_width(&label, 2),
            y - 5,
            &label,
            2,
            black,
        );
        v += ys;
    }
    let xs = nice_step(xmax);
    let mut v = 0.0;
    while v <= xmax + 1e-9 {
        let x = sx(v) as i64;
        c.rect(x, y0, x, y1, grey);
        let label = fmt_tick(v, xs);
        c.text(
            x - Canvas::text_width(&label, 2) / 2,
            y1 + 6,
            &label,
            2,
            black,
        );
        v += xs;
    }
    c.rect(left, y0, left, y1, black);
    c.rect(left, y1, right, y1, black);
    c.text(left, top + 4, title, 3, black);
    // The legend, right-aligned on the title line.
    let mut lx = right;
    for l in lines.iter().rev().filter(|l| !l.name.is_empty()) {
        lx -= Canvas::text_width(l.name, 2) + 24;
        c.rect(lx, top + 8, lx + 14, top + 12, l.color);
        c.text(lx + 18, top + 6, l.name, 2, black);
    }
    for l in lines {
        let (pts, color) = (l.pts, l.color);
        if bars {
            let w = ((right - left) as f64 / xmax).max(1.0);
            for &(x, y) in pts {
                let (bx, by) = (sx(x), sy(y));
                c.rect(
                    bx as i64 + 1,
                    by as i64,
                    (bx + w) as i64 - 1,
                    sy(ymin.max(0.0)) as i64,
                    color,
                );
            }
            continue;
        }
        for w in pts.windows(2) {
            c.line(sx(w[0].0), sy(w[0].1), sx(w[1].0), sy(w[1].1), color, 2);
        }
        for &(x, y) in pts {
            c.rect(
                sx(x) as i64 - 2,
                sy(y) as i64 - 2,
                sx(x) as i64 + 2,
                sy(y) as i64 + 2,
                color,
            );
        }
    }
}

/// What a session log's plot shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Curves {
    /// The run: world, task, seed and settings, from the log's start record.
    pub heading: String,
    /// The top panel's title (track % or return).
    pub title: String,
    /// Each finished taught episode: (end minute, value).
    pub taught: Vec<(f64, f64)>,
    /// The policy without the teacher during the run: (minute, mean value).
    pub alone: Vec<(f64, f64)>,
    /// Corrections per minute: (minute, count).
    pub corrections: Vec<(f64, f64)>,
    /// Minutes the log covers.
    pub minutes: f64,
}

/// The run a start record describes, in one line: world (task), seed and
/// the learner's and teacher's main settings.
pub fn heading(start: &serde_json::Value) -> String {
    let world = start["env"]
        .as_str()
        .or(start["preset"].as_str())
        .unwrap_or("?");
    let mut h = world.to_string();
    if let Some(t) = start["task"].as_str() {
        h += &format!(" {t}");
    }
    if let Some(s) = start["settings"].as_str() {
        h += &format!(", {s} settings");
    }
    h += &format!(", seed {}", start["seed"]);
    let l = &start["learner_config"];
    if let Some(lr) = l["optimizer"]["lr"].as_f64() {
        let opt = l["optimizer"]["kind"].as_str().unwrap_or("").to_lowercase();
        h += &format!(", {opt} lr {}", (lr as f32));
    }
    if let Some(b) = l["use_buffer"].as_bool() {
        h += if b { ", buffer on" } else { ", no buffer" };
    }
    if let Some(n) = l["average_ticks"].as_u64().filter(|n| *n > 0) {
        h += &format!(", average {n} ticks");
    }
    match l["batch_delay"].as_u64() {
        Some(0) => h += ", inline",
        Some(d) => h += &format!(", offload d {d}"),
        None => {}
    }
    if let Some(p) = start["feedback"]["p_err"].as_f64() {
        h += &format!(", p_err {p}");
    }
    h
}

/// The plot's series of a log: taught episodes (the last one if the run
/// ended during it is left out: it was cut short, not failed), the policy
/// alone, corrections per minute.
pub fn series(log: &SessionLog, metric: &str) -> Result<Curves, String> {
    let episodes: Vec<_> = log
        .entries()
        .filter_map(|e| match e {
            LogEntry::Episode(ep) => Some(*ep),
            _ => None,
        })
        .collect();
    let progress = match metric {
        "progress" => true,
        "return" => false,
        "auto" => !episodes.is_empty() && episodes.iter().all(|e| e.progress >= 0.0),
        other => {
            return Err(format!(
                "--metric: \"{other}\" is not one of return, progress, auto"
            ))
        }
    };
    let top: Vec<(f64, f64)> = episodes
        .iter()
        .filter(|e| e.end.is_some())
        .map(|e| {
            (
                e.end_minute,
                if progress { 100.0 * e.progress } else { e.ret },
            )
        })
        .collect();
    let t0 = log.ticks().next().map(|t| t.deadline_ns).unwrap_or(0);
    let mut per_min: Vec<u64> = Vec::new();
    let mut last_min = 0.0f64;
    for t in log.ticks() {
        let m = t.deadline_ns.saturating_sub(t0) as f64 / 60e9;
        last_min = last_min.max(m);
        if t.flags & flags::CORRECTED != 0 {
            let i = m as usize;
            if per_min.len() <= i {
                per_min.resize(i + 1, 0);
            }
            per_min[i] += 1;
        }
    }
    let alone: Vec<(f64, f64)> = log
        .entries()
        .filter_map(|e| match e {
            LogEntry::Score(v) if v["error"].is_null() => {
                let mean = v["mean"].as_f64()?;
                // A score's track % is already in per cent; a plot of the
                // return shows the return.
                let track = v["metric"] == "track_percent";
                (track == progress).then_some((v["minute"].as_f64()?, mean))
            }
            _ => None,
        })
        .collect();
    let minutes = last_min
        .max(top.last().map(|p| p.0).unwrap_or(0.0))
        .max(alone.last().map(|p| p.0).unwrap_or(0.0));
    per_min.resize(minutes.ceil().max(1.0) as usize, 0);
    let bottom = per_min
        .iter()
        .enumerate()
        .map(|(i, n)| (i as f64, *n as f64))
        .collect();
    let title = if progress { "track %" } else { "return" };
    Ok(Curves {
        heading: log.start().map(heading).unwrap_or_default(),
        title: title.into(),
        taught: top,
        alone,
        corrections: bottom,
        minutes,
    })
}

/// The summary a path names: a `.json` file, or a run folder holding
/// `summary.json` (`None`: the path is a session log).
fn summary_path(p: &Path) -> Option<PathBuf> {
    if p.is_dir() && p.join("summary.json").is_file() {
        return Some(p.join("summary.json"));
    }
    (p.extension().is_some_and(|e| e == "json")).then(|| p.to_path_buf())
}

/// The plot's series of a desk run's summary (taught episodes, the curve
/// alone, each episode's corrections in the minute it ended).
pub fn series_from_summary(v: &serde_json::Value, metric: &str) -> Result<Curves, String> {
    let episodes = v["episodes"]
        .as_array()
        .ok_or("the summary has no episodes (is it a dcoach-robot --summary file?)")?;
    let has_track = !episodes.is_empty() && episodes.iter().all(|e| e["track_fraction"].is_f64());
    let progress = match metric {
        "progress" => true,
        "return" => false,
        "auto" => has_track,
        other => {
            return Err(format!(
                "--metric: \"{other}\" is not one of return, progress, auto"
            ))
        }
    };
    let mut taught = Vec::new();
    let mut per_min: Vec<f64> = Vec::new();
    for e in episodes {
        let m = e["end_minute"].as_f64().unwrap_or(0.0);
        let i = m as usize;
        if per_min.len() <= i {
            per_min.resize(i + 1, 0.0);
        }
        per_min[i] += e["corrections"].as_f64().unwrap_or(0.0);
        if e["end"] == "run_end" {
            continue;
        }
        let y = if progress {
            100.0 * e["track_fraction"].as_f64().unwrap_or(0.0)
        } else {
            e["return"].as_f64().unwrap_or(0.0)
        };
        taught.push((m, y));
    }
    let track = v["alone"]["metric"] == "track_percent";
    let alone: Vec<(f64, f64)> = v["alone"]["curve"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|p| p["error"].is_null() && track == progress)
        .filter_map(|p| Some((p["minute"].as_f64()?, p["mean"].as_f64()?)))
        .collect();
    let minutes = v["sim_minutes"].as_f64().unwrap_or(0.0);
    per_min.resize(minutes.ceil().max(1.0) as usize, 0.0);
    let corrections = per_min
        .into_iter()
        .enumerate()
        .map(|(i, n)| (i as f64, n))
        .collect();
    // The summary holds what the start record holds, under other keys.
    let c = &v["config"];
    let start = serde_json::json!({
        "env": v["env"], "task": v["task"], "seed": v["seed"],
        "settings": c["settings"],
        "learner_config": {
            "optimizer": {"kind": c["optimizer"], "lr": c["lr"]},
            "use_buffer": c["use_buffer"],
            "batch_delay": c["batch_delay"],
            "average_ticks": c["average_ticks"],
        },
        "feedback": {"p_err": c["p_err"]},
    });
    Ok(Curves {
        heading: heading(&start),
        title: if progress { "track %" } else { "return" }.into(),
        taught,
        alone,
        corrections,
        minutes,
    })
}

/// Runs `dcoach plot`.
pub fn run(a: Args) -> Result<(), String> {
    let cv = match summary_path(&a.log) {
        Some(p) => {
            let text =
                dcoach_agent::files::read_text_bounded(&p, dcoach_agent::files::MAX_TEXT_BYTES)
                    .map_err(|e| format!("{}: {e}", p.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| format!("{}: not a JSON summary ({e})", p.display()))?;
            series_from_summary(&v, &a.metric).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => series(&SessionLog::open(&a.log)?, &a.metric)?,
    };
    let minutes = cv.minutes.max(cv.corrections.len() as f64);
    let top = [
        Line {
            pts: &cv.taught,
            color: TAUGHT,
            name: "taught episodes",
        },
        Line {
            pts: &cv.alone,
            color: ALONE,
            name: "policy alone",
        },
    ];
    let bottom = [Line {
        pts: &cv.corrections,
        color: CORRECTIONS,
        name: "",
    }];
    figure(
        &a.out,
        (a.width, a.height),
        &cv.heading,
        minutes,
        &cv.title,
        &top,
        "corrections per minute",
        &bottom,
    )
    .map_err(|e| format!("--out {e}"))?;
    println!(
        "plot: {}: {} taught episodes, {} scores of the policy alone, {} minutes, {} corrections -> {}",
        cv.heading,
        cv.taught.len(),
        cv.alone.len(),
        cv.corrections.len(),
        cv.corrections.iter().map(|p| p.1).sum::<f64>(),
        a.out.display()
    );
    Ok(())
}
