//! Every built-in type is found through typetag's registry alone, documented field by field, and
//! shown by `kle3 list`; nothing here names a type by hand.

use kle3::experiment::catalogue;

#[test]
fn every_registered_type_is_documented_with_every_field() {
    let roles = catalogue();
    assert_eq!(roles.len(), 7, "the seven roles of an experiment file");
    for (title, _, types) in &roles {
        assert!(!types.is_empty(), "[{title}] has no registered type");
        for t in types {
            assert!(
                !t.summary.is_empty(),
                "[{title}] {}: no doc comment",
                t.name
            );
            for (field, doc) in &t.fields {
                // documented's FIELD_DOCS are paired with serde's field list by position: a
                // renamed, skipped or flattened field would leave one of them without a doc.
                assert!(
                    !doc.is_empty(),
                    "[{title}] {} field `{field}` has no doc",
                    t.name
                );
            }
        }
    }
}

#[test]
fn kle3_list_shows_every_registered_type_and_field() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kle3"))
        .arg("list")
        .output()
        .expect("kle3 runs");
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).expect("utf-8");
    for (title, _, types) in catalogue() {
        let section = text
            .split(&format!("[{title}]\n"))
            .nth(1)
            .unwrap_or_else(|| panic!("kle3 list has no [{title}]:\n{text}"));
        let section = section.split("\n[").next().unwrap_or_default();
        for t in types {
            let line = format!("  {:<22} {}", t.name, t.summary);
            assert!(section.contains(&line), "[{title}] lacks `{line}`");
            for (field, doc) in &t.fields {
                let line = format!("      {field:<18} {doc}");
                assert!(
                    section.contains(&line),
                    "[{title}] {} lacks `{line}`",
                    t.name
                );
            }
        }
    }
}

#[test]
fn a_misspelt_type_in_a_file_is_answered_with_the_registered_name() {
    // Each registered type, misspelt (last letter dropped) in the role's own line of a shipped
    // experiment, is refused with that type as the suggestion.
    let text = std::fs::read_to_string("examples/point_coverage.toml").expect("shipped example");
    let lines = [
        ("world] / [model", "type = \"point_mass\""),
        ("policy", "type = \"lqr\""),
        ("task", "type = \"quadratic\""),
        ("measure", "type = \"gaussian_mixture\""),
        ("baseline", "type = \"policy_only\""),
    ];
    for (title, line) in lines {
        let (_, _, types) = catalogue()
            .into_iter()
            .find(|(t, _, _)| *t == title)
            .expect("role");
        let names: Vec<&str> = types.iter().map(|t| t.name.as_str()).collect();
        for name in &names {
            let typo = &name[..name.len() - 1];
            if names.iter().filter(|n| n.starts_with(typo)).count() > 1 {
                continue; // another name is as close
            }
            let bad = text.replacen(line, &format!("type = \"{typo}\""), 1);
            let file = kle3::experiment::ExperimentFile::parse(
                &bad,
                std::path::Path::new("examples/typo.toml"),
            )
            .expect("parses");
            let e = kle3::experiment::Experiment::from_file(file).expect_err("refused");
            assert!(
                e.message.contains(&format!("did you mean `{name}`?")),
                "[{title}] {typo}: {}",
                e.message
            );
        }
    }
}

#[test]
fn kle3_list_documents_every_field_of_the_plain_sections() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kle3"))
        .arg("list")
        .output()
        .expect("kle3 runs");
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let sections = kle3::experiment::registry::sections();
    assert_eq!(
        sections.iter().map(|s| s.0).collect::<Vec<_>>(),
        ["coverage", "explore", "run", "evaluation"]
    );
    for (section, names, docs) in sections {
        assert_eq!(names.len(), docs.len());
        let body = text
            .split(&format!("[{section}]\n"))
            .nth(1)
            .unwrap_or_else(|| panic!("no [{section}]"));
        for (n, d) in names.iter().zip(docs) {
            assert!(!d.trim().is_empty(), "[{section}] {n} has no doc");
            assert!(
                body.contains(&format!("      {n:<18} ")),
                "[{section}] {n} not listed"
            );
        }
    }
}
