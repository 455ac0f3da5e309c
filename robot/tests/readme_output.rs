//! The README's "What the main job prints" is what the main job prints:
//! every sample line of its output blocks matches a line of a short run of
//! the main job (numbers and "…" stand for any words, or none).
#![cfg(feature = "desk")]

use std::process::Command;

/// The README's code blocks after "## What the main job prints", up to the
/// next section.
fn sample_lines() -> Vec<String> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("README.md at the repository's root");
    let section = readme
        .split("## What the main job prints")
        .nth(1)
        .expect("the README has a \"What the main job prints\" section");
    let section = section.split("\n## ").next().unwrap_or(section);
    let mut lines = Vec::new();
    let mut inside = false;
    for l in section.lines() {
        if l.starts_with("```") {
            inside = !inside;
        } else if inside && !l.trim().is_empty() {
            lines.push(l.to_string());
        }
    }
    lines
}

/// Whether `line` matches `sample`: words equal in order, a number or "…"
/// in the sample standing for any run of characters.
fn matches(sample: &str, line: &str) -> bool {
    let wild = |w: &str| {
        w == "…" || w.contains('…') || w.trim_end_matches([',', ';', ':']).parse::<f64>().is_ok()
    };
    let s: Vec<&str> = sample.split_whitespace().collect();
    let l: Vec<&str> = line.split_whitespace().collect();
    // Greedy word matching with wildcards spanning one or more words.
    fn go(s: &[&str], l: &[&str], wild: &dyn Fn(&str) -> bool) -> bool {
        match s.split_first() {
            None => l.is_empty(),
            Some((w, rest)) if wild(w) => (0..=l.len()).any(|k| go(rest, &l[k..], wild)),
            Some((w, rest)) => l.first() == Some(w) && go(rest, &l[1..], wild),
        }
    }
    go(&s, &l, &wild)
}

#[test]
fn every_sample_line_of_the_readme_matches_the_main_jobs_output() {
    let dir = std::env::temp_dir().join(format!("dcoach-readme-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_dcoach-robot"))
        .args(["--minutes", "0.5", "--eval-episodes", "2", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let samples = sample_lines();
    assert!(samples.len() >= 5, "{samples:?}");
    for s in &samples {
        assert!(
            text.lines().any(|l| matches(s, l)),
            "the README's line\n  {s}\nmatches no line the main job printed:\n{text}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_matcher_takes_numbers_and_ellipses_as_any_value_and_nothing_else() {
    assert!(matches(
        "episode 9 minute 2.71 end completed",
        "episode 3 minute 0.12 end completed"
    ));
    assert!(matches("weights sha256 …", "weights sha256 abc123"));
    assert!(matches("a …; b", "a 1 2 3; b"));
    assert!(!matches("episode 9 end completed", "episode 9 end failed"));
    assert!(!matches("weights sha256 …", "weights sha512 abc"));
}
