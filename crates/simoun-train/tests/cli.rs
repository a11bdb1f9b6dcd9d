//! The `simoun` command line: help wherever it is asked for, clear errors for bad options.

use std::process::{Command, Output};

fn simoun(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simoun"))
        .args(args)
        .output()
        .expect("run simoun")
}

#[test]
fn help_after_a_command_prints_the_usage() {
    for args in [
        &["--help"][..],
        &["train", "--help"],
        &["bench", "update", "--help"],
        &["train", "--task", "walker-walk", "-h"],
    ] {
        let out = simoun(args);
        assert!(out.status.success(), "{args:?}: {out:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("usage: simoun"), "{args:?}: {text}");
        assert!(text.contains("bench update"), "{args:?}: {text}");
    }
}

#[test]
fn bad_options_name_what_was_expected() {
    let out = simoun(&["bench", "update", "--batches", "64"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown option --batches"), "{err}");
    assert!(err.contains("--batch"), "{err}");

    let out = simoun(&["bench", "update", "--batch", "64,x"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`x` is not a batch size"), "{err}");
}
