//! A desk run's settings as a file (feature `desk`): `--print-settings`
//! writes every setting of the run, each preset default filled in, as
//! TOML; `--settings FILE.toml` runs them again. A recipe's keys are the
//! desk flags' names grouped in sections, so a flag given with
//! `--settings FILE.toml` overrides that one value, and a recipe can be
//! kept, shared and edited instead of a line of fifteen flags.

use dcoach_agent::desk::{DeskOptions, World};
use dcoach_agent::optim::OptimizerKind;
use std::path::Path;

/// The recipe's sections and, in each, its keys and the flag each stands for.
const KEYS: &[(&str, &[(&str, &str)])] = &[
    ("", &[("sim", "--sim"), ("settings", "--settings")]),
    (
        "world",
        &[
            ("encoder", "--encoder"),
            ("task", "--task"),
            ("track", "--track"),
            ("realtime", "--realtime"),
            ("eval_episodes", "--eval-episodes"),
            ("score_every", "--score-every"),
            ("score_episodes", "--score-episodes"),
            ("no_progress_steps", "--no-progress-steps"),
            ("teaching_tracks", "--teaching-tracks"),
        ],
    ),
    ("run", &[("minutes", "--minutes"), ("seed", "--seed")]),
    (
        "learner",
        &[
            ("learner", "--learner"),
            ("batch_delay", "--batch-delay"),
            ("optimizer", "--adam|--sgd"),
            ("lr", "--lr"),
            ("buffer", "--no-buffer"),
            ("error_magnitude", "--error-magnitude"),
            ("buffer_capacity", "--buffer-capacity"),
            ("replay_interval", "--replay-interval"),
            ("single_step", "--single-step"),
            ("average_ticks", "--average-ticks"),
            ("label_low_slack", "--label-low-slack"),
            ("heads", "--heads"),
            ("turn_episodes", "--turn-episodes"),
            ("twin_immediate_after", "--twin-immediate-after"),
            ("mirror", "--mirror"),
            ("motion", "--motion"),
        ],
    ),
    (
        "teacher",
        &[
            ("p_err", "--p-err"),
            ("alpha", "--alpha"),
            ("tau", "--tau"),
            ("dead_zone", "--dead-zone"),
            ("lateral_accel", "--teacher-lateral-accel"),
            ("gas_gain", "--teacher-gas-gain"),
            ("horizon_max", "--teacher-horizon-max"),
        ],
    ),
];

/// A TOML string literal (JSON's escapes are TOML's basic-string escapes).
fn quoted(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_default()
}

/// A list of numbers as TOML (`{:?}`: the shortest text that reads back
/// to the same bits).
fn list<T: std::fmt::Debug>(v: &[T]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The recipe of `o`, whose every setting is filled in
/// (`dcoach_agent::desk::resolved`).
pub fn to_toml(o: &DeskOptions) -> String {
    let mut s = String::new();
    let mut put = |line: String| {
        s += &line;
        s.push('\n');
    };
    put("# dcoach-robot settings: `dcoach-robot --settings THIS.toml` runs them".into());
    put("# again; a flag given with it overrides that value.".into());
    put(format!("sim = {}", quoted(o.world.sim.name())));
    put(format!(
        "settings = {}",
        quoted(if o.world.refined { "refined" } else { "paper" })
    ));
    put(String::new());
    put("[world]".into());
    if let Some(e) = &o.world.encoder {
        put(format!("encoder = {}", quoted(&e.display().to_string())));
    }
    if o.world.sim == World::Duckie {
        put(format!("task = {}", quoted(o.world.task.name())));
        let track = o
            .world
            .track
            .map_or("all", |i| dcoach_sims::duckie::LAYOUTS[i].0);
        put(format!("track = {}", quoted(track)));
    }
    put(format!("realtime = {}", o.world.realtime));
    put(format!("eval_episodes = {}", o.world.eval_episodes));
    put(format!("score_every = {:?}", o.world.score_every));
    let score_episodes = o
        .world
        .score_episodes
        .unwrap_or_else(|| dcoach_agent::desk::alone::default_episodes(o.world.sim));
    put(format!("score_episodes = {score_episodes}"));
    if let Some(n) = o.world.no_progress_steps {
        put(format!("no_progress_steps = {n}"));
    }
    if let Some(n) = o.world.teaching_tracks {
        put(format!("teaching_tracks = {n}"));
    }
    put(String::new());
    put("[run]".into());
    put(format!("minutes = {:?}", o.run.minutes));
    put(format!("seed = {}", o.run.seed));
    put(String::new());
    put("[learner]".into());
    if let Some(m) = o.learner.mode {
        put(format!("learner = {}", quoted(m.name())));
    }
    if let Some(d) = o.learner.batch_delay {
        put(format!("batch_delay = {d}"));
    }
    if let Some(k) = o.learner.optimizer {
        let name = match k {
            OptimizerKind::Adam => "adam",
            OptimizerKind::Sgd => "sgd",
        };
        put(format!("optimizer = {}", quoted(name)));
    }
    if let Some(lr) = o.learner.lr {
        put(format!("lr = {lr:?}"));
    }
    put(format!("buffer = {}", o.learner.use_buffer));
    for (key, v) in [
        ("buffer_capacity", o.learner.buffer_capacity),
        ("replay_interval", o.learner.replay_interval),
        ("average_ticks", o.learner.average_ticks),
        ("turn_episodes", o.learner.turn_episodes),
        ("twin_immediate_after", o.learner.twin_immediate_after),
    ] {
        if let Some(v) = v {
            put(format!("{key} = {v}"));
        }
    }
    if let Some(e) = o.learner.error_magnitude {
        put(format!("error_magnitude = {e:?}"));
    }
    if let Some(w) = o.learner.single_step {
        put(format!("single_step = {w:?}"));
    }
    if let Some(v) = &o.learner.label_low_slack {
        put(format!("label_low_slack = {}", list(v)));
    }
    if let Some(n) = o.learner.heads {
        put(format!("heads = {n}"));
    }
    for (key, v) in [("mirror", o.learner.mirror), ("motion", o.learner.motion)] {
        if let Some(v) = v {
            put(format!("{key} = {v}"));
        }
    }
    put(String::new());
    put("[teacher]".into());
    put(format!("p_err = {:?}", o.teacher.p_err));
    for (key, v) in [
        ("alpha", o.teacher.alpha),
        ("tau", o.teacher.tau),
        ("lateral_accel", o.teacher.lateral_accel),
        ("gas_gain", o.teacher.gas_gain),
        ("horizon_max", o.teacher.horizon_max),
    ] {
        if let Some(v) = v {
            put(format!("{key} = {v:?}"));
        }
    }
    if let Some(v) = &o.teacher.dead_zone {
        put(format!("dead_zone = {}", list(v)));
    }
    s
}

/// The value of `v` as it is written after its flag, or why not.
fn flag_value(v: &toml::Value) -> Result<String, String> {
    Ok(match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => format!("{f:?}"),
        toml::Value::Array(a) => a
            .iter()
            .map(|x| match x {
                toml::Value::Integer(_) | toml::Value::Float(_) => flag_value(x),
                _ => Err("a list of numbers".to_string()),
            })
            .collect::<Result<Vec<_>, _>>()?
            .join(","),
        _ => return Err("a string, a number or a list of numbers".into()),
    })
}

/// The flags the recipe in `path` stands for, leaving out each one that
/// `given` (the command line's own flags) sets itself.
pub fn flags(path: &Path, given: &[String]) -> Result<Vec<String>, String> {
    let name = path.display();
    let text = dcoach_agent::files::read_text_bounded(path, dcoach_agent::files::MAX_TEXT_BYTES).map_err(|e| {
        format!("--settings {name}: cannot read the settings file: {e}; write one with --print-settings > {name}")
    })?;
    let table: toml::Table = text
        .parse()
        .map_err(|e| format!("--settings {name}: not a TOML settings file: {e}"))?;
    let has = |flag: &str| {
        given
            .iter()
            .any(|g| g == flag || g.starts_with(&format!("{flag}=")))
    };
    let mut out = Vec::new();
    let mut take = |section: &str, key: &str, v: &toml::Value| -> Result<(), String> {
        let at = if section.is_empty() {
            key.to_string()
        } else {
            format!("[{section}] {key}")
        };
        let flag = KEYS
            .iter()
            .find(|(s, _)| *s == section)
            .and_then(|(_, keys)| keys.iter().find(|(k, _)| *k == key))
            .map(|(_, f)| *f)
            .ok_or_else(|| {
                let known: Vec<&str> = KEYS
                    .iter()
                    .find(|(s, _)| *s == section)
                    .map(|(_, keys)| keys.iter().map(|(k, _)| *k).collect())
                    .unwrap_or_default();
                format!(
                    "--settings {name}: {at}: unknown setting; expected one of: {}",
                    known.join(", ")
                )
            })?;
        let bad = |what: &str| format!("--settings {name}: {at}: expected {what}");
        match (key, v) {
            ("settings", toml::Value::String(n)) if n != "paper" && n != "refined" => {
                return Err(bad(
                    "\"paper\" or \"refined\" (a settings file names no other file)",
                ))
            }
            ("optimizer", toml::Value::String(k)) => {
                if !has("--adam") && !has("--sgd") {
                    match k.as_str() {
                        "adam" => out.push("--adam".into()),
                        "sgd" => out.push("--sgd".into()),
                        _ => return Err(bad("\"adam\" or \"sgd\"")),
                    }
                }
            }
            ("buffer" | "realtime", toml::Value::Boolean(b)) => {
                let on = if key == "buffer" { !b } else { *b };
                let f = if key == "buffer" { "--no-buffer" } else { flag };
                if on && !has(f) {
                    out.push(f.into());
                }
            }
            ("mirror" | "motion", toml::Value::Boolean(b)) => {
                if !has(flag) {
                    out.extend([flag.to_string(), if *b { "on" } else { "off" }.into()]);
                }
            }
            ("optimizer" | "buffer" | "realtime" | "mirror" | "motion", _) => {
                return Err(bad("true or false (optimizer: \"adam\" or \"sgd\")"))
            }
            (_, v) => {
                let value = flag_value(v).map_err(|w| bad(&w))?;
                if !has(flag) {
                    out.extend([flag.to_string(), value]);
                }
            }
        }
        Ok(())
    };
    for (k, v) in &table {
        match v {
            toml::Value::Table(t) => {
                if !KEYS.iter().any(|(s, _)| s == k && !s.is_empty()) {
                    return Err(format!(
                        "--settings {name}: [{k}]: unknown section; expected world, run, learner, teacher"
                    ));
                }
                for (key, v) in t {
                    take(k, key, v)?;
                }
            }
            v => take("", k, v)?,
        }
    }
    Ok(out)
}

/// The command line with a `--settings FILE` (a recipe: a `.toml` name, a
/// path, or an existing file; not `paper` or `refined`) replaced by the flags the file stands for, put first so the
/// command line's own flags keep their place.
pub fn expand(args: Vec<String>) -> Result<Vec<String>, String> {
    let mut i = 1;
    while i < args.len() {
        let (file, width) = match args[i].strip_prefix("--settings=") {
            Some(v) => (v.to_string(), 1),
            None if args[i] == "--settings" && i + 1 < args.len() => (args[i + 1].clone(), 2),
            None => {
                i += 1;
                continue;
            }
        };
        // A name (paper, refined, or a mistyped one) is the flag parser's.
        let is_file = file.ends_with(".toml") || file.contains('/') || Path::new(&file).is_file();
        if !is_file {
            i += width;
            continue;
        }
        let mut rest: Vec<String> = args[1..i].to_vec();
        rest.extend_from_slice(&args[i + width..]);
        let mut out = vec![args[0].clone()];
        out.extend(flags(Path::new(&file), &rest)?);
        out.extend(rest);
        return expand(out);
    }
    Ok(args)
}
