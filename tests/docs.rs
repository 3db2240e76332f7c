//! The documentation belongs to the product: every text file speaks of what the program
//! does, never of how it was made; every relative link of every Markdown file leads to
//! a file (and a heading) that exists; every "docs/physics.md, fact N" cited anywhere
//! is fact N of docs/physics.md; nothing cites a file outside the repository; and every
//! test docs/reliability.md names for a promise exists.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The words are written with a `|` inside, removed before use, so that this file does
/// not hold them itself.
fn word(w: &str) -> String {
    w.replace('|', "")
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file of the repository that git does not ignore, tracked or new, as paths
/// relative to the root; without git (a source archive), every file under the root but
/// `target/` and `.git/`.
fn repository_files() -> Vec<PathBuf> {
    let listed = Command::new("git")
        .args(["ls-files", "-z", "--cached", "--others", "--exclude-standard"])
        .current_dir(root())
        .output();
    match listed {
        Ok(o) if o.status.success() => o
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| PathBuf::from(String::from_utf8_lossy(p).into_owned()))
            .filter(|p| root().join(p).is_file())
            .collect(),
        _ => {
            let mut files = Vec::new();
            walk(&root(), Path::new(""), &mut files);
            files
        }
    }
}

fn walk(root: &Path, dir: &Path, files: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(root.join(dir)).expect("a readable folder");
    for entry in entries {
        let entry = entry.expect("a readable entry");
        let rel = dir.join(entry.file_name());
        let kind = entry.file_type().expect("a file type");
        if kind.is_dir() {
            if rel != Path::new("target") && rel != Path::new(".git") {
                walk(root, &rel, files);
            }
        } else if kind.is_file() {
            files.push(rel);
        }
    }
}

/// Every text file (valid UTF-8 without a NUL byte) with its text.
fn text_files() -> Vec<(PathBuf, String)> {
    let files: Vec<(PathBuf, String)> = repository_files()
        .into_iter()
        .filter_map(|p| {
            let bytes = std::fs::read(root().join(&p)).expect("a readable file");
            let text = String::from_utf8(bytes).ok()?;
            (!text.contains('\0')).then_some((p, text))
        })
        .collect();
    assert!(
        files.iter().any(|(p, _)| p == Path::new("README.md")),
        "the repository's files were not found"
    );
    files
}

/// The byte offsets where `needle` (lower case) occurs in `line` as a whole word,
/// case-insensitively.
fn whole_words(line: &str, needle: &str) -> Vec<usize> {
    let lower = line.to_lowercase();
    let boundary = |c: Option<char>| c.is_none_or(|c| !c.is_alphanumeric() && c != '_');
    lower
        .match_indices(needle)
        .filter(|&(i, _)| {
            boundary(lower[..i].chars().next_back()) && boundary(lower[i + needle.len()..].chars().next())
        })
        .map(|(i, _)| i)
        .collect()
}

/// What in `line` tells how the product was made: a tracker's number, the occasion a
/// figure was taken on, a change told against what came before it.
fn history_words(line: &str) -> Vec<String> {
    let lower = line.to_lowercase();
    let mut found = Vec::new();
    for w in ["sess|ion", "sess|ions", "sitt|ing", "sitt|ings"].map(word) {
        for i in whole_words(line, &w) {
            // An X11 session or a Wayland session is the user's, not ours.
            let before = &lower[..i];
            if !(before.ends_with("x11 ") || before.ends_with("wayland ")) {
                found.push(w.clone());
            }
        }
    }
    for w in ["iss|ue", "iss|ues"].map(word) {
        for i in whole_words(line, &w) {
            let rest = lower[i + w.len()..].trim_start_matches([' ', '#']);
            if rest.starts_with(|c: char| c.is_ascii_digit()) {
                found.push(format!("{w} N"));
            }
        }
    }
    for phrase in ["before this cha|nge", "round of wo|rk", "rounds of wo|rk"].map(word) {
        if lower.contains(&phrase) {
            found.push(phrase);
        }
    }
    found
}

#[test]
fn no_file_tells_how_the_product_was_made() {
    let mut bad = Vec::new();
    for (path, text) in text_files() {
        for (n, line) in text.lines().enumerate() {
            for w in history_words(line) {
                bad.push(format!("{}:{}: \"{w}\": {}", path.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "say what the program does and why, not how it was made:\n{}",
        bad.join("\n")
    );
}

/// The anchor GitHub gives a heading: lower case, spaces to hyphens, every other
/// character but letters, digits, `-` and `_` dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .flat_map(char::to_lowercase)
        .collect()
}

/// The lines of a Markdown text outside fenced code blocks, with their numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut fenced = false;
    let mut lines = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            lines.push((n + 1, line));
        }
    }
    lines
}

/// The anchors of a Markdown file's headings, numbered as GitHub numbers repeats.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut all = BTreeSet::new();
    for (_, line) in prose_lines(text) {
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if (1..=6).contains(&hashes) && line[hashes..].starts_with(' ') {
            let base = slug(line[hashes..].trim().trim_end_matches('#'));
            let count = seen.entry(base.clone()).or_insert(0);
            all.insert(if *count == 0 {
                base.clone()
            } else {
                format!("{base}-{count}")
            });
            *count += 1;
        }
    }
    all
}

/// The link targets of a Markdown line, `[text](target)` and `![alt](target)`, outside
/// inline code.
fn link_targets(line: &str) -> Vec<String> {
    let prose: String = line
        .split('`')
        .enumerate()
        .map(|(i, part)| if i % 2 == 0 { part } else { "" })
        .collect::<Vec<_>>()
        .join(" ");
    let mut targets = Vec::new();
    let mut rest = prose.as_str();
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        match after.find(')') {
            Some(end) => {
                let target = after[..end].split_whitespace().next().unwrap_or("");
                targets.push(target.to_string());
                rest = &after[end..];
            }
            None => break,
        }
    }
    targets
}

/// What is wrong with a relative link `target` of the Markdown file `from`, if anything.
fn broken_link(from: &Path, from_text: &str, target: &str) -> Option<String> {
    if target.is_empty() {
        return Some("an empty link".to_string());
    }
    if target.contains("://") || target.starts_with("mailto:") {
        return None;
    }
    let (file, anchor) = match target.split_once('#') {
        Some((file, anchor)) => (file, Some(anchor)),
        None => (target, None),
    };
    let text = if file.is_empty() {
        from_text.to_string()
    } else {
        let path = root().join(from.parent().unwrap_or(Path::new(""))).join(file);
        if !path.exists() {
            return Some(format!("{file} does not exist"));
        }
        if anchor.is_none() || !file.ends_with(".md") {
            return None;
        }
        std::fs::read_to_string(&path).expect("a readable Markdown file")
    };
    let anchor = anchor?;
    (!anchors(&text).contains(anchor)).then(|| format!("{file}#{anchor}: no such heading"))
}

#[test]
fn every_relative_link_of_every_markdown_file_resolves() {
    let mut bad = Vec::new();
    let mut links = 0;
    for (path, text) in text_files() {
        if path.extension().is_none_or(|e| e != "md") {
            continue;
        }
        for (n, line) in prose_lines(&text) {
            for target in link_targets(line) {
                links += 1;
                if let Some(why) = broken_link(&path, &text, &target) {
                    bad.push(format!("{}:{n}: ({target}): {why}", path.display()));
                }
            }
        }
    }
    assert!(links > 20, "only {links} links found: is the parser right?");
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
}

/// The physics' file name, written so that this file does not cite it.
fn physics_md() -> String {
    word("phys|ics.md")
}

/// The fact numbers cited in `text` as "docs/physics.md, fact N" (or without the
/// comma).
fn cited_facts(text: &str) -> Vec<u32> {
    let name = physics_md();
    let mut facts = Vec::new();
    for (i, _) in text.match_indices(&name) {
        let rest = text[i + name.len()..].trim_start_matches(',').trim_start();
        if let Some(rest) = rest.strip_prefix("fact ") {
            let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
            if let Ok(n) = digits.parse() {
                facts.push(n);
            }
        }
    }
    facts
}

/// The numbers of the items of docs/physics.md's "Facts" list.
fn facts_of(physics: &str) -> Vec<u32> {
    let section = physics
        .split("\n## Facts\n")
        .nth(1)
        .expect("docs/physics.md has a section \"## Facts\"");
    let section = section.split("\n## ").next().unwrap_or(section);
    section
        .lines()
        .filter_map(|line| line.split_once(". ").and_then(|(n, _)| n.parse().ok()))
        .collect()
}

#[test]
fn every_cited_fact_is_in_docs_physics_md() {
    let physics = std::fs::read_to_string(root().join("docs/physics.md")).expect("docs/physics.md");
    let facts = facts_of(&physics);
    let numbered: Vec<u32> = (1..=facts.len() as u32).collect();
    assert_eq!(facts, numbered, "the facts are numbered 1, 2, ... in order");
    let mut bad = Vec::new();
    let mut cited = 0;
    for (path, text) in text_files() {
        for (n, line) in text.lines().enumerate() {
            for fact in cited_facts(line) {
                cited += 1;
                if !facts.contains(&fact) {
                    bad.push(format!("{}:{}: fact {fact}", path.display(), n + 1));
                }
            }
        }
    }
    assert!(cited >= 10, "only {cited} citations found: is the parser right?");
    assert!(bad.is_empty(), "cited, but not in docs/physics.md:\n{}", bad.join("\n"));
}

/// What in `line` of the file `path` cites a file outside the repository, or the
/// physics by a name a reader cannot find.
fn outside_citations(path: &Path, line: &str) -> Vec<String> {
    let mut found = Vec::new();
    for outside in ["../sha|red", "sha|red/phys|ics.md"].map(word) {
        if line.contains(&outside) {
            found.push(outside);
        }
    }
    // A link within docs/ names the file alone; everywhere else the path says docs/.
    if !path.starts_with("docs") {
        for (i, _) in line.match_indices(&physics_md()) {
            if !line[..i].ends_with("docs/") {
                found.push(format!("{} without docs/", physics_md()));
            }
        }
    }
    found
}

#[test]
fn nothing_cites_a_file_outside_the_repository() {
    let mut bad = Vec::new();
    for (path, text) in text_files() {
        for (n, line) in text.lines().enumerate() {
            for what in outside_citations(&path, line) {
                bad.push(format!("{}:{}: {what}: {}", path.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(bad.is_empty(), "cite the repository's own files:\n{}", bad.join("\n"));
}

/// The tests a table of `docs/reliability.md` names for a promise, as (file, name): the
/// last cell of a row, each name after the `tests/...` file it belongs to.
fn named_tests(text: &str) -> Vec<(String, String)> {
    let mut named = Vec::new();
    for line in text.lines().filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.split('|').collect();
        let Some(held) = cells.len().checked_sub(2).map(|i| cells[i]) else {
            continue;
        };
        let mut file = None;
        for (i, part) in held.split('`').enumerate() {
            if i % 2 == 0 {
                continue;
            }
            if part.starts_with("tests/") {
                file = Some(part.to_string());
            } else if let Some(file) = &file
                && part
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            {
                named.push((file.clone(), part.to_string()));
            }
        }
    }
    named
}

#[test]
fn the_reliability_table_names_tests_that_exist() {
    let text = std::fs::read_to_string(root().join("docs/reliability.md")).expect("docs/reliability.md");
    let named = named_tests(&text);
    assert!(
        named.len() >= 30,
        "only {} tests named: is the parser right?",
        named.len()
    );
    let mut bad = Vec::new();
    for (file, name) in named {
        let source = std::fs::read_to_string(root().join(&file)).unwrap_or_default();
        if !source.contains(&format!("fn {name}(")) {
            bad.push(format!("{file}: no test {name}"));
        }
    }
    assert!(bad.is_empty(), "docs/reliability.md names:\n{}", bad.join("\n"));
}

/// Each check finds what it looks for, and nothing in the lines it must let pass.
#[test]
fn the_checks_catch_what_they_look_for() {
    assert_eq!(history_words(&word("Measured in one sitt|ing.")), [word("sitt|ing")]);
    assert_eq!(history_words(&word("As iss|ue 13's table says")), [word("iss|ue N")]);
    assert_eq!(history_words(&word("(Iss|ue #9 item 4)")), [word("iss|ue N")]);
    assert_eq!(
        history_words(&word("Before this cha|nge it was slower")),
        [word("before this cha|nge")]
    );
    assert_eq!(history_words(&word("The SESS|ION after")), [word("sess|ion")]);
    assert!(history_words(&word("under an X11 sess|ion or a Wayland sess|ion")).is_empty());
    assert!(history_words("an issue with the input; possession; sittingroom").is_empty());

    assert_eq!(slug("The book's experiment"), "the-books-experiment");
    assert_eq!(slug("Tuning: `pendubot tune`"), "tuning-pendubot-tune");
    assert_eq!(slug("The five parameters (5.1)"), "the-five-parameters-51");
    let text = "# A\n## Facts\n```\n## Not a heading\n```\n## Facts\n";
    let found = anchors(text);
    assert!(found.contains("facts") && found.contains("facts-1") && !found.contains("not-a-heading"));
    assert_eq!(
        link_targets("see [x](a.md#b), ![p](../p.png) but not `[y](z.md)`"),
        ["a.md#b", "../p.png"]
    );
    let readme = Path::new("README.md");
    assert!(broken_link(readme, "", "docs/physics.md#facts").is_none());
    assert!(broken_link(readme, "", "docs/physics.md#no-such-heading").is_some());
    assert!(broken_link(readme, "", "docs/no-such-file.md").is_some());
    assert!(broken_link(readme, "## Here\n", "#here").is_none());
    assert!(broken_link(readme, "## Here\n", "#there").is_some());

    let cites = word("(docs/phys|ics.md, fact 2) and docs/phys|ics.md fact 14");
    assert_eq!(cited_facts(&cites), [2, 14]);
    assert_eq!(
        facts_of("x\n## Facts\n\n1. **A.** a\n   b\n2. **B.** c\n## Next\n3. no\n"),
        [1, 2]
    );

    let code = Path::new("src/sim/mod.rs");
    assert_eq!(
        outside_citations(code, &word("formulas in sha|red/phys|ics.md")).len(),
        2
    );
    assert_eq!(outside_citations(code, &word("see ../sha|red/notes")).len(), 1);
    assert_eq!(outside_citations(code, &word("(phys|ics.md, fact 2)")).len(), 1);
    assert!(outside_citations(code, &word("(docs/phys|ics.md, fact 2)")).is_empty());
    let link = word("[facts](phys|ics.md#facts)");
    assert!(outside_citations(Path::new("docs/cli.md"), &link).is_empty());

    let row = "| a promise, `simulate` | `tests/cli.rs`: `a`, `b_2`; `tests/ui.rs`: `c` (under Xvfb) |";
    let cli = |n: &str| ("tests/cli.rs".to_string(), n.to_string());
    assert_eq!(
        named_tests(row),
        [cli("a"), cli("b_2"), ("tests/ui.rs".to_string(), "c".to_string())]
    );
}
