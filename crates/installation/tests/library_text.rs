//! The libraries' messages, warnings and reports name option fields and library items
//! (`TrackingOptions::sample_period_s = 0.05`), never the command line's flags: a library
//! or Python user has no `--sample-period-s`. The CLI maps the fields back to its flags
//! where it prints (`crates/cli/src/flag_names.rs`). This test reads the string literals of
//! every library crate's non-test source (`crates/*/src`, without the front ends `cli` and
//! `python`) and refuses `--` followed by a letter, except in the files listed with why.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Files whose string literals may name flags, with why. An entry whose file no longer
/// names one fails the test, so the list only shrinks.
const ALLOWED: &[(&str, &str)] = &[
    // NOISE.toml's header says which commands read the file, as its first line names the
    // command that wrote it; the CLI and the Python binding write the same file.
    ("installation/src/noise_fit.rs", "NOISE.toml's header"),
    // The MCAP log's schema describes the summary as `track --json` prints it.
    ("mcap/src/schema.rs", "MCAP schema text"),
    // The reproduction report's pages tell the reader which command reproduces a figure.
    ("report/src/html.rs", "report pages"),
    ("report/src/experiments/complete_system.rs", "report pages"),
    ("report/src/run.rs", "report pages"),
];

/// The string literals of Rust source `text` (their raw text between the quotes), without
/// comments, character literals and the `#[cfg(test)]` modules.
fn string_literals(text: &str) -> Vec<String> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let rest = &text[i..];
        if rest.starts_with("//") {
            i += rest.find('\n').unwrap_or(rest.len());
        } else if rest.starts_with("/*") {
            i += rest.find("*/").map_or(rest.len(), |e| e + 2);
        } else if rest.starts_with("#[cfg(test)]") && (i == 0 || b[i - 1] == b'\n') {
            // Test modules stand at the end of a file.
            break;
        } else if b[i] == b'r' && (rest.starts_with("r\"") || rest.starts_with("r#")) {
            let hashes = rest[1..].bytes().take_while(|c| *c == b'#').count();
            if rest.as_bytes().get(1 + hashes) != Some(&b'"') {
                i += 1;
                continue;
            }
            let start = i + 2 + hashes;
            let close = format!("\"{}", "#".repeat(hashes));
            let end = text[start..].find(&close).map_or(text.len(), |e| start + e);
            out.push(text[start..end].to_string());
            i = end + close.len();
        } else if b[i] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            out.push(text[i + 1..j.min(b.len())].to_string());
            i = j + 1;
        } else if b[i] == b'\'' {
            // A character literal ('a', '\'', '"'), else a lifetime.
            if b.get(i + 1) == Some(&b'\\') {
                i += 2;
                while i < b.len() && b[i] != b'\'' {
                    i += 1;
                }
                i += 1;
            } else if let Some(c) = rest[1..].chars().next()
                && rest[1 + c.len_utf8()..].starts_with('\'')
            {
                i += 2 + c.len_utf8();
            } else {
                i += 1;
            }
        } else {
            i += 1;
        }
    }
    out
}

/// The flags (`--word`, not inside a word as in `a--b`) that `literal` names.
fn flags_in(literal: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = literal;
    while let Some(at) = rest.find("--") {
        let after = &rest[at + 2..];
        let in_a_word = rest[..at]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !in_a_word && after.starts_with(|c: char| c.is_ascii_lowercase()) {
            let word: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            out.push(format!("--{word}"));
        }
        rest = after;
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Per library source file (relative to `crates/`), the flags its string literals name.
fn flags_by_file() -> BTreeMap<String, Vec<String>> {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("crates/")
        .to_path_buf();
    let mut by_file = BTreeMap::new();
    let mut names: Vec<_> = std::fs::read_dir(&crates)
        .expect("crates/")
        .map(|e| e.expect("a directory entry").path())
        .collect();
    names.sort();
    for krate in names {
        let name = krate.file_name().unwrap().to_string_lossy().to_string();
        if name == "cli" || name == "python" || !krate.join("src").is_dir() {
            continue;
        }
        let mut files = Vec::new();
        rust_files(&krate.join("src"), &mut files);
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            let flags: Vec<String> = string_literals(&text)
                .iter()
                .flat_map(|l| flags_in(l))
                .collect();
            if !flags.is_empty() {
                let rel = f
                    .strip_prefix(&crates)
                    .unwrap()
                    .to_string_lossy()
                    .to_string();
                by_file.insert(rel, flags);
            }
        }
    }
    by_file
}

#[test]
fn no_library_text_names_a_command_line_flag() {
    let by_file = flags_by_file();
    let allowed: BTreeMap<&str, &str> = ALLOWED.iter().copied().collect();
    let unlisted: Vec<String> = by_file
        .iter()
        .filter(|(f, _)| !allowed.contains_key(f.as_str()))
        .map(|(f, flags)| format!("{f}: {}", flags.join(" ")))
        .collect();
    assert!(
        unlisted.is_empty(),
        "library texts that name flags (name the option field instead, and map it to the flag \
         in crates/cli/src/flag_names.rs):\n{}",
        unlisted.join("\n")
    );
    let stale: Vec<&str> = allowed
        .keys()
        .filter(|f| !by_file.contains_key(**f))
        .copied()
        .collect();
    assert!(
        stale.is_empty(),
        "ALLOWED lists files that name no flag: {stale:?}"
    );
}

#[test]
fn the_scanner_finds_flags_in_strings_only() {
    let src = "// a comment with --flag\n\
               /* a block --comment */\n\
               fn f<'a>(x: &'a str) -> char { let _ = \"take --sample-period-s 1\"; \
               let _ = r#\"raw \"--raw-flag\" text\"#; let _ = \"a--b -- c --1\"; '\"' }\n\
               const S: &str = \"continued \\\n --over-lines\";\n\
               #[cfg(test)]\nmod tests { const T: &str = \"--in-a-test\"; }\n";
    let flags: Vec<String> = string_literals(src)
        .iter()
        .flat_map(|l| flags_in(l))
        .collect();
    assert_eq!(flags, ["--sample-period-s", "--raw-flag", "--over-lines"]);
}
