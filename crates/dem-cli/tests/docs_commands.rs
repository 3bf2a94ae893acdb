//! Every `dem` command the README and docs/ show is one the binary accepts, and the
//! shipped files they name exist: the commands in `sh` blocks parse whole; the
//! ones quoted in the prose parse but for the arguments the sentence leaves out
//! (`dem campaign` alone names the command). What they compute is tested where it
//! is measured; CI runs the examples on fresh outputs.

use std::path::{Path, PathBuf};

use clap::Parser;
use clap::error::ErrorKind;
use dem_cli::cli::Cli;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The README and every page of docs/.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    v.extend(docs);
    v
}

/// A command line as a shell splits it: words, with '...' and "..." quoting.
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut word = String::new();
    let mut quote: Option<char> = None;
    let mut any = false;
    for c in line.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), c) => word.push(c),
            (None, '\'' | '"') => {
                quote = Some(c);
                any = true;
            }
            (None, c) if c.is_whitespace() => {
                if any || !word.is_empty() {
                    out.push(std::mem::take(&mut word));
                }
                any = false;
            }
            (None, c) => word.push(c),
        }
    }
    if any || !word.is_empty() {
        out.push(word);
    }
    out
}

/// The `dem` invocations of a shell line: its comment dropped, split at `&&`,
/// `;` and `|`, `cargo run ... -p dem-cli --` read as `dem`.
fn invocations(line: &str) -> Vec<Vec<String>> {
    let line = match line.find(" #") {
        Some(k) => &line[..k],
        None if line.trim_start().starts_with('#') => "",
        None => line,
    };
    line.split("&&")
        .flat_map(|s| s.split([';', '|']))
        .filter_map(|s| {
            let w = words(s.trim());
            if w.first().map(String::as_str) == Some("dem") {
                Some(w)
            } else if w.first().map(String::as_str) == Some("cargo")
                && let Some(k) = w.iter().position(|x| x == "--")
                && w.windows(2).any(|p| p[0] == "-p" && p[1] == "dem-cli")
            {
                Some(
                    std::iter::once("dem".to_string())
                        .chain(w[k + 1..].iter().cloned())
                        .collect(),
                )
            } else {
                None
            }
        })
        .collect()
}

/// The shipped files a command names (data/, examples/, bench/, docs/): each exists.
fn missing_files(w: &[String]) -> Vec<String> {
    w.iter()
        .map(|t| t.trim_end_matches([',', '.', ')', ':']))
        .filter(|t| {
            ["data/", "examples/", "bench/", "docs/"]
                .iter()
                .any(|p| t.starts_with(p))
        })
        .filter(|t| !root().join(t).exists())
        .map(str::to_string)
        .collect()
}

/// A value written as its name, as usages do: `N`, `FILE`, `P1,P2,...`.
fn placeholder(w: &str) -> bool {
    w.chars().any(|c| c.is_ascii_uppercase())
        && w.chars()
            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || ",._".contains(c))
}

struct Shown {
    page: String,
    line: usize,
    words: Vec<String>,
    /// In an `sh` block (whole), or quoted in a sentence (may leave arguments out).
    whole: bool,
}

/// Every `dem` command of a page: the lines of its `sh` blocks, and the inline code
/// spans of its prose that begin with `dem ` (a span may wrap a line).
fn shown(page: &Path) -> Vec<Shown> {
    let text = std::fs::read_to_string(page).unwrap();
    let name = page.file_name().unwrap().to_string_lossy().into_owned();
    let mut out = Vec::new();
    let mut fence: Option<String> = None;
    // Prose as one string with the line each character came from.
    let mut prose = String::new();
    let mut prose_line = Vec::new();
    for (k, line) in text.lines().enumerate() {
        if let Some(rest) = line.trim_start().strip_prefix("```") {
            fence = match fence {
                Some(_) => None,
                None => Some(rest.trim().to_string()),
            };
            prose.push('\n');
            prose_line.push(k + 1);
            continue;
        }
        match fence.as_deref() {
            Some("sh") => out.extend(invocations(line).into_iter().map(|w| Shown {
                page: name.clone(),
                line: k + 1,
                words: w,
                whole: true,
            })),
            Some(_) => {}
            None => {
                for c in line.chars().chain(std::iter::once(' ')) {
                    prose.push(c);
                    prose_line.push(k + 1);
                }
                if line.trim().is_empty() {
                    // A blank line ends any span.
                    prose.push('\n');
                    prose_line.push(k + 1);
                }
            }
        }
    }
    let chars: Vec<char> = prose.chars().collect();
    let mut k = 0;
    while k < chars.len() {
        if chars[k] == '`' {
            let end = (k + 1..chars.len()).find(|&j| chars[j] == '`' || chars[j] == '\n');
            match end {
                Some(j) if chars[j] == '`' => {
                    let span: String = chars[k + 1..j].iter().collect();
                    for w in invocations(&span) {
                        out.push(Shown {
                            page: name.clone(),
                            line: prose_line[k],
                            words: w,
                            whole: false,
                        });
                    }
                    k = j + 1;
                    continue;
                }
                Some(j) => k = j,
                None => break,
            }
        }
        k += 1;
    }
    out
}

#[test]
fn every_dem_command_the_docs_show_is_one_the_binary_accepts() {
    let mut seen = 0;
    let mut wrong = Vec::new();
    for page in pages() {
        for s in shown(&page) {
            seen += 1;
            let at = format!("{}:{}: `{}`", s.page, s.line, s.words.join(" "));
            // A sentence may show a usage: `[--flag V]` for an optional flag.
            let words: Vec<String> = if s.whole {
                s.words.clone()
            } else {
                s.words
                    .iter()
                    .map(|w| w.trim_matches(['[', ']']).to_string())
                    .collect()
            };
            match Cli::try_parse_from(&words) {
                Ok(_) => {}
                // A sentence names a command or a flag without its file or
                // value, or gives the value as a placeholder (`-n N`).
                Err(e)
                    if !s.whole
                        && (matches!(
                            e.kind(),
                            ErrorKind::MissingRequiredArgument
                                | ErrorKind::MissingSubcommand
                                | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
                        ) || (matches!(
                            e.kind(),
                            ErrorKind::InvalidValue | ErrorKind::ValueValidation
                        ) && (words.iter().any(|w| placeholder(w))
                            || words.last().is_some_and(|w| w.starts_with("--"))))) => {}
                Err(e) => wrong.push(format!("{at}: {}", e.render().to_string().trim())),
            }
            for f in missing_files(&s.words) {
                wrong.push(format!("{at}: names {f}, which is not in the repository"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "commands the docs show that dem refuses:\n{}",
        wrong.join("\n")
    );
    // The README's blocks alone show more than twenty.
    assert!(seen > 60, "only {seen} commands found: the scan is broken");
}

#[test]
fn the_scan_finds_commands_in_blocks_and_in_wrapped_prose() {
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("p.md");
    std::fs::write(
        &page,
        "Run `dem run\nscene.toml --xdmf` then `dem plot`.\n\n```sh\nmkdir -p s && dem study x.toml -o s   # a study\ncargo run --release -p dem-cli -- run a.toml\n```\n`not dem`\n",
    )
    .unwrap();
    let got: Vec<(usize, String, bool)> = shown(&page)
        .into_iter()
        .map(|s| (s.line, s.words.join(" "), s.whole))
        .collect();
    assert_eq!(
        got,
        vec![
            (5, "dem study x.toml -o s".to_string(), true),
            (6, "dem run a.toml".to_string(), true),
            (1, "dem run scene.toml --xdmf".to_string(), false),
            (2, "dem plot".to_string(), false),
        ]
    );
    // And a refused one is refused.
    assert!(Cli::try_parse_from(["dem", "run", "a.toml", "--no-such-flag"]).is_err());
}
