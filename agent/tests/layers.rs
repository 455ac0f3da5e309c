//! The agent's modules import one way: each sits on a layer, and a module
//! may use only modules on its own layer or below (issue 33). The graph is
//! read from the sources themselves (`crate::m` and, inside `desk`,
//! `super::m`), test modules left out; a module missing from [`LAYERS`]
//! fails too, so a new one has to be placed.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Bottom to top; a module on layer i may import modules on layers 0..=i.
const LAYERS: &[&[&str]] = &[
    // Arithmetic, the file frame and time, independent of the learner.
    &[
        "math",
        "frame",
        "alloc_count",
        "clock",
        "rt",
        "model",
        "buffer",
        "mapping",
    ],
    &["gemm"],
    &["nn", "optim", "encoder"],
    // Algorithm 1, and what an observation is made of.
    &["learner", "motion", "rgb96"],
    // The presets (learner data), the checkpoint format, hashes, atomic and
    // bounded file access, the frames files read through it.
    &["preset", "duckie", "checkpoint", "files"],
    &["npy"],
    &["offload"],
    &["runtime"],
    // Observers (RGB 96x96, gray camera), the session log, the console.
    &["rgb96_observer", "gray_observer", "session_log", "console"],
    &["session", "replay", "bench"],
    // The desk layer on top: options and summary, one module per world, the dispatch.
    &["desk::options"],
    &["desk::summary"],
    // The curve alone: the policy scored without the teacher during a run.
    &["desk::alone"],
    &["desk::cartpole", "desk::car_racing", "desk::duckie"],
    &["desk"],
    &["experiment"],
];

fn layer_of(m: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&m))
}

/// The module path of `file` under `src` (`desk/mod.rs` is `desk`).
fn module_name(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .filter(|c| c != "mod")
        .collect();
    parts.join("::")
}

/// The modules `text` names as `prefix` + an identifier.
fn names_after(text: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find(prefix) {
        rest = &rest[i + prefix.len()..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
            .collect();
        if !name.is_empty() {
            out.push(name);
        }
    }
    out
}

fn imports(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = vec![src.to_path_buf()];
    let mut graph = BTreeMap::new();
    while let Some(p) = files.pop() {
        if p.is_dir() {
            files.extend(std::fs::read_dir(&p).unwrap().map(|e| e.unwrap().path()));
            continue;
        }
        if p.extension().is_none_or(|e| e != "rs") || p.ends_with("lib.rs") {
            continue;
        }
        let name = module_name(src, &p);
        let text = std::fs::read_to_string(&p).unwrap();
        let body = text.split("#[cfg(test)]").next().unwrap();
        let top = name.split("::").next().unwrap().to_string();
        let mut used = BTreeSet::new();
        for line in body.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for m in names_after(line, "crate::") {
                if m != top {
                    used.insert(m);
                }
            }
            if top == "desk" && name != "desk" {
                for m in names_after(line, "super::") {
                    used.insert(format!("desk::{m}"));
                }
            }
        }
        graph.insert(name, used);
    }
    graph
}

#[test]
fn no_module_imports_one_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let graph = imports(&src);
    assert!(graph.len() > 30, "read only {} modules", graph.len());
    let mut wrong = Vec::new();
    for (m, used) in &graph {
        let Some(own) = layer_of(m) else {
            wrong.push(format!("{m}: not in LAYERS; place it"));
            continue;
        };
        for u in used {
            match layer_of(u) {
                None => wrong.push(format!("{m} imports {u}, which is not in LAYERS")),
                Some(l) if l > own => wrong.push(format!(
                    "{m} (layer {own}) imports {u} (layer {l}), a module above it"
                )),
                _ => {}
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_check_sees_an_import_from_above() {
    // The reader itself: an import from a higher module is found.
    assert_eq!(
        names_after(
            "use crate::desk::options; let x = crate::runtime::Hal {",
            "crate::"
        ),
        ["desk", "runtime"]
    );
    assert!(layer_of("runtime") < layer_of("desk"));
    assert!(layer_of("desk::summary") > layer_of("desk::options"));
}
