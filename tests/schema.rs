//! `kle3 schema` and the parser agree: every shipped experiment validates against the schema,
//! and what the parser refuses as an unknown field or type the schema refuses too.

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn experiment_files() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in ["examples", "examples/half_cheetah"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let text = std::fs::read_to_string(&p).unwrap();
                // Training files (`kle3 train`) have their own sections.
                if !text.contains("\n[train]") {
                    out.push(p);
                }
            }
        }
    }
    out.sort();
    out
}

fn as_json(text: &str) -> serde_json::Value {
    serde_json::to_value(toml::from_str::<toml::Table>(text).unwrap()).unwrap()
}

#[test]
fn every_shipped_example_validates_against_the_schema() {
    let schema = kle3::experiment::schema::experiment_schema();
    let v = jsonschema::validator_for(&schema).expect("the schema is a valid JSON Schema");
    let files = experiment_files();
    assert!(files.len() >= 10, "{files:?}");
    for f in files {
        let doc = as_json(&std::fs::read_to_string(&f).unwrap());
        let errors: Vec<String> = v
            .iter_errors(&doc)
            .map(|e| format!("{e} at {}", e.instance_path()))
            .collect();
        assert!(errors.is_empty(), "{}: {errors:#?}", f.display());
    }
}

#[test]
fn the_schema_refuses_what_the_parser_refuses() {
    let schema = kle3::experiment::schema::experiment_schema();
    let v = jsonschema::validator_for(&schema).unwrap();
    let text = std::fs::read_to_string(root().join("examples/point_coverage.toml")).unwrap();
    for (old, new) in [
        ("horizon = 0.6", "horizn = 0.6"), // unknown [explore] field
        ("type = \"lqr\"", "type = \"lqr\"\nqq = [1.0]"), // unknown field of a type
        ("[run]", "[rnu]"),                // unknown section
        ("dt = 0.02", "dt = \"fast\""),    // wrong type
        ("trials = 1", "trials = 2.5"),
    ] {
        assert!(text.contains(old));
        let doc = as_json(&text.replacen(old, new, 1));
        assert!(!v.is_valid(&doc), "the schema accepts `{new}`");
    }
    // A plugin's type cannot be checked by the schema: it is accepted with any parameters.
    let doc = as_json(&text.replacen(
        "type = \"lqr\"",
        "type = \"my_plugin_policy\"\nanything = 1",
        1,
    ));
    assert!(v.is_valid(&doc));
}
