//! Shared by the hostile-input tests: the shipped examples with edits applied, parsed and
//! refused, and where a text occurs.
#![allow(dead_code)]

use std::path::PathBuf;

use kle3::experiment::{ConfigError, Experiment, ExperimentFile};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped example `name` with each `(old, new)` replaced (each must occur).
pub fn edited(name: &str, edits: &[(&str, &str)]) -> (String, PathBuf) {
    let path = root().join("examples").join(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (a, b) in edits {
        assert!(text.contains(a), "{name} has no `{a}`");
        text = text.replacen(a, b, 1);
    }
    (text, path)
}

pub fn refused(name: &str, edits: &[(&str, &str)]) -> ConfigError {
    let (text, path) = edited(name, edits);
    match ExperimentFile::parse(&text, &path).and_then(Experiment::from_file) {
        Ok(_) => panic!("{edits:?} was accepted"),
        Err(e) => e,
    }
}

/// (line, column) of the first occurrence of `needle` in `text`, 1-based.
pub fn position(text: &str, needle: &str) -> (usize, usize) {
    let off = text.find(needle).unwrap();
    let line = text[..off].matches('\n').count() + 1;
    let col = off - text[..off].rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

pub const POINT: &str = "point_coverage.toml";

/// The shipped training file with `(old, new)` replaced, loaded from its own folder.
pub fn train_refused(old: &str, new: &str) -> ConfigError {
    let (text, path) = edited("half_cheetah/stand.toml", &[(old, new)]);
    let copy = path.with_file_name(format!("hostile-{}.toml", std::process::id()));
    std::fs::write(&copy, text).unwrap();
    let result = kle3::experiment::train::TrainJob::load(&copy);
    std::fs::remove_file(&copy).unwrap();
    match result {
        Ok(_) => panic!("{new} was accepted"),
        Err(e) => e,
    }
}
