//! The shape of the source tree: each top-level module imports only the modules above
//! it in the order of `src/lib.rs` (so there are no import cycles), and no source file
//! grows past 700 lines.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The modules in the order data flows; each may use only those before it.
const ORDER: [&str; 13] = [
    "model",
    "control",
    "sim",
    "scenario",
    "summary",
    "export",
    "gpu",
    "batch",
    "robustness",
    "app",
    "render",
    "ui",
    "cli",
];

const MAX_LINES: usize = 700;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file belongs to (`src/batch/cpu.rs` -> `batch`).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src");
    let first = rel.components().next().expect("a component");
    first.as_os_str().to_string_lossy().trim_end_matches(".rs").to_string()
}

/// The top-level modules a file names through `crate::` outside its tests.
fn crate_uses(text: &str) -> BTreeSet<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or(text);
    let mut used = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // `use crate::{a::X, b};`
            let inner = &group[..group.find('}').unwrap_or(group.len())];
            for item in inner.split(',') {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                used.insert(name);
            }
        } else {
            let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            used.insert(name);
        }
    }
    used.retain(|n| ORDER.contains(&n.as_str()));
    used
}

#[test]
fn each_module_imports_only_the_modules_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut wrong = Vec::new();
    for file in &files {
        let module = module_of(&src, file);
        let Some(rank) = ORDER.iter().position(|m| *m == module) else {
            assert!(
                matches!(module.as_str(), "lib" | "main"),
                "{}: a top-level module missing from ORDER",
                file.display()
            );
            continue;
        };
        let text = std::fs::read_to_string(file).expect("read");
        for used in crate_uses(&text) {
            let used_rank = ORDER.iter().position(|m| *m == used).expect("in ORDER");
            if used_rank > rank {
                wrong.push(format!("{} ({module}) uses {used}", file.display()));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the order {ORDER:?}:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_order_is_the_one_lib_rs_declares() {
    let lib = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).expect("lib.rs");
    let declared: BTreeSet<&str> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
        .collect();
    let ordered: BTreeSet<&str> = ORDER.into_iter().collect();
    assert_eq!(declared, ordered);
    // The doc comment lists them in the same order.
    let doc: String = lib
        .lines()
        .filter(|l| l.starts_with("//!"))
        .collect::<Vec<_>>()
        .join(" ");
    let positions: Vec<usize> = ORDER
        .iter()
        .map(|m| {
            doc.find(&format!("[`{m}`]"))
                .unwrap_or_else(|| panic!("{m} in lib.rs's doc"))
        })
        .collect();
    assert!(
        positions.windows(2).all(|w| w[0] < w[1]),
        "lib.rs's doc lists {ORDER:?} in order"
    );
}

#[test]
fn the_crate_use_scanner_reads_grouped_and_plain_paths() {
    let uses =
        crate_uses("use crate::{model::State, sim};\nfn f() { crate::gpu::wait(); }\n#[cfg(test)]\nuse crate::ui;");
    let names: Vec<&str> = uses.iter().map(String::as_str).collect();
    assert_eq!(names, ["gpu", "model", "sim"]);
}

#[test]
fn no_source_file_is_over_700_lines() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in ["src", "tests", "benches"] {
        rust_files(&root.join(dir), &mut files);
    }
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let lines = std::fs::read_to_string(f).expect("read").lines().count();
            (lines > MAX_LINES).then(|| format!("{}: {lines} lines", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "over {MAX_LINES} lines:\n{}", long.join("\n"));
}
