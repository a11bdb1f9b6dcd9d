//! The `simoun` command line: help for every subcommand, clear errors naming the option
//! for bad options and values.

use std::process::{Command, Output};

fn simoun(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simoun"))
        .args(args)
        .output()
        .expect("run simoun")
}

#[test]
fn every_subcommand_has_its_help() {
    for (args, usage, option) in [
        (&["--help"][..], "Usage: simoun <COMMAND>", "bench"),
        (&["train", "--help"], "Usage: simoun train", "--resume"),
        (
            &["train", "--task", "walker-walk", "-h"],
            "Usage: simoun train",
            "--set",
        ),
        (&["eval", "--help"], "Usage: simoun eval", "--episodes"),
        (&["bench", "--help"], "Usage: simoun bench", "update"),
        (
            &["bench", "env", "--help"],
            "Usage: simoun bench env",
            "--action-repeat",
        ),
        (
            &["bench", "replay", "--help"],
            "Usage: simoun bench replay",
            "--transitions",
        ),
        (
            &["bench", "update", "--help"],
            "Usage: simoun bench update",
            "--interaction",
        ),
    ] {
        let out = simoun(args);
        assert!(out.status.success(), "{args:?}: {out:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(usage), "{args:?}: {text}");
        assert!(text.contains(option), "{args:?}: {text}");
    }
}

/// The error of a failing call, which must name what is wrong.
fn error_of(args: &[&str]) -> String {
    let out = simoun(args);
    assert!(!out.status.success(), "{args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn bad_options_and_values_name_the_option() {
    let err = error_of(&["bench", "update", "--batches", "64"]);
    assert!(err.contains("--batches"), "{err}");
    assert!(err.contains("--batch"), "suggests the near option: {err}");
    let err = error_of(&["bench", "update", "--batch", "64,x"]);
    assert!(err.contains("'x'") && err.contains("--batch"), "{err}");
    let err = error_of(&["bench", "update", "--rounds", "0"]);
    assert!(err.contains("--rounds"), "{err}");
    let err = error_of(&["bench", "update", "--interaction", "sideways"]);
    assert!(
        err.contains("--interaction") && err.contains("structural"),
        "{err}"
    );
    let err = error_of(&["bench", "update", "--only-default", "maybe"]);
    assert!(err.contains("--only-default"), "{err}");
    let err = error_of(&["bench", "env", "--steps", "three"]);
    assert!(err.contains("--steps"), "{err}");
    let err = error_of(&["train", "--observation", "sound"]);
    assert!(
        err.contains("--observation") && err.contains("pixels"),
        "{err}"
    );
    let err = error_of(&["train", "--resume", "somewhere", "--task", "walker-walk"]);
    assert!(err.contains("--resume") && err.contains("--task"), "{err}");
    let err = error_of(&["train", "--config", "x.toml", "--observation", "state"]);
    assert!(err.contains("--observation"), "{err}");
    let err = error_of(&["train", "--seed", "one"]);
    assert!(err.contains("--seed"), "{err}");
    let err = error_of(&["eval"]);
    assert!(err.contains("RUN_DIR"), "{err}");
    let err = error_of(&["fly"]);
    assert!(err.contains("fly"), "{err}");
    let err = error_of(&["bench", "update", "--backend", "abacus"]);
    assert!(err.contains("--backend") && err.contains("abacus"), "{err}");
}
