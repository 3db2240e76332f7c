//! Helpers shared by the tests that run the real binary.

use std::process::{Command, Output};

pub fn pendubot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pendubot"))
        .args(args)
        .output()
        .expect("the binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A bad input: `args` plus each output flag pointed at a file in a fresh folder must
/// exit with code 2 and `message`, never panic, and leave the folder empty.
#[track_caller]
pub fn assert_rejected_with(args: &[&str], outputs: &[(&str, &str)], message: &str) {
    let dir = tempfile::tempdir().expect("temp dir");
    let paths: Vec<(String, String)> = outputs
        .iter()
        .map(|(flag, name)| (flag.to_string(), dir.path().join(name).to_string_lossy().into_owned()))
        .collect();
    let mut all: Vec<&str> = args.to_vec();
    for (flag, path) in &paths {
        all.extend([flag.as_str(), path.as_str()]);
    }
    let o = pendubot(&all);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(message), "{args:?}: expected '{message}' in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").collect();
    assert!(left.is_empty(), "{args:?} left files behind: {left:?}");
}
