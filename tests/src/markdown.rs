//! Checks of the repository's Markdown, as pure functions of a file's text: the words that narrate how
//! the work went (which must stay out of documentation written for users), and the file paths a
//! document names (which must exist). `tests/tests/docs.rs` runs them over the repository.

use std::path::{Path, PathBuf};

/// Phrases that narrate how the work went instead of describing the software. Matched
/// case-insensitively as whole words, across line breaks, outside code spans.
pub const NARRATIVE: &[&str] = &[
    "session",
    "sessions",
    "sitting",
    "sittings",
    "tonight",
    "yesterday",
    "this machine",
    "today's",
    "that night",
    "earlier session",
];

/// One narrative phrase found in a text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NarrativeHit {
    /// 1-based line of the phrase's first character.
    pub line: usize,
    /// What was found, in lower case: a phrase of [`NARRATIVE`] or `issue N`.
    pub phrase: String,
}

/// A file path named by a text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PathMention {
    /// 1-based line of the mention.
    pub line: usize,
    /// The path as written, without a `#anchor`.
    pub path: String,
    /// Whether it is the target of a Markdown link `[…](path)`, which is relative to the file's folder.
    pub link: bool,
}

/// The text as one lower-case line of words: code spans (between equal runs of backticks, fenced
/// blocks too) blanked, every run of whitespace one space, `’` as `'`; with the 1-based source line
/// of every character.
fn prose(text: &str) -> (Vec<char>, Vec<usize>) {
    let chars: Vec<char> = text.chars().collect();
    let backticks = |from: usize| chars[from..].iter().take_while(|&&c| c == '`').count();
    let (mut out, mut lines) = (Vec::new(), Vec::new());
    let (mut line, mut i) = (1, 0);
    while i < chars.len() {
        if chars[i] == '`' {
            let run = backticks(i);
            let close = (i + run..chars.len())
                .find(|&j| chars[j - 1] != '`' && chars[j] == '`' && backticks(j) == run);
            if let Some(j) = close {
                line += chars[i..j + run].iter().filter(|&&c| c == '\n').count();
                push_prose(' ', line, &mut out, &mut lines);
                i = j + run;
                continue;
            }
        }
        push_prose(chars[i], line, &mut out, &mut lines);
        if chars[i] == '\n' {
            line += 1;
        }
        i += 1;
    }
    (out, lines)
}

/// Appends `c` of source line `line` to the prose: lower case, whitespace as one space.
fn push_prose(c: char, line: usize, out: &mut Vec<char>, lines: &mut Vec<usize>) {
    let c = match c {
        c if c.is_whitespace() => ' ',
        '’' => '\'',
        c => c.to_lowercase().next().unwrap_or(c),
    };
    if c == ' ' && out.last() == Some(&' ') {
        return;
    }
    out.push(c);
    lines.push(line);
}

/// Whether `c` continues a word (so that `session_id` or `sessions` do not contain "session").
fn word_char(c: &char) -> bool {
    c.is_alphanumeric() || *c == '_'
}

/// Whether `chars[at..]` starts with `phrase` as a whole word (no letter or digit either side).
fn word_at(chars: &[char], at: usize, phrase: &[char]) -> bool {
    let end = at + phrase.len();
    let boundary = |c: Option<&char>| c.is_none_or(|c| !word_char(c));
    chars.get(at..end) == Some(phrase)
        && (at == 0 || boundary(chars.get(at - 1)))
        && boundary(chars.get(end))
}

/// Every narrative phrase of `text`: the phrases of [`NARRATIVE`] and "issue N" / "issue #N" /
/// "issues N" (an issue number of the project's tracker).
pub fn narrative_hits(text: &str) -> Vec<NarrativeHit> {
    let (chars, lines) = prose(text);
    let phrases: Vec<Vec<char>> = NARRATIVE.iter().map(|p| p.chars().collect()).collect();
    let mut hits = Vec::new();
    for at in 0..chars.len() {
        for phrase in &phrases {
            if word_at(&chars, at, phrase) {
                hits.push(NarrativeHit {
                    line: lines[at],
                    phrase: phrase.iter().collect(),
                });
            }
        }
        if let Some(number) = issue_number_at(&chars, at) {
            hits.push(NarrativeHit {
                line: lines[at],
                phrase: format!("issue {number}"),
            });
        }
    }
    hits
}

/// The number N when `chars[at..]` reads "issue N", "issue #N" or "issues N" as whole words.
fn issue_number_at(chars: &[char], at: usize) -> Option<String> {
    let word: Vec<char> = "issue".chars().collect();
    if (at > 0 && word_char(&chars[at - 1])) || chars.get(at..at + 5)? != word {
        return None;
    }
    let mut i = at + 5;
    if chars.get(i) == Some(&'s') {
        i += 1;
    }
    if chars.get(i) != Some(&' ') {
        return None;
    }
    i += 1;
    if chars.get(i) == Some(&'#') {
        i += 1;
    }
    let digits: String = chars[i..]
        .iter()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    let after = chars.get(i + digits.len());
    (!digits.is_empty() && after.is_none_or(|c| !word_char(c))).then_some(digits)
}

/// Characters a path token can hold.
fn path_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || "_-./*…{}~+".contains(c)
}

/// Every file path `text` names: the targets of Markdown links (not `http…`, `mailto:` or a bare
/// `#anchor`), and every other token with a `/` in it made of path characters.
pub fn path_mentions(text: &str) -> Vec<PathMention> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(open) = rest.find("](") {
            let after = &rest[open + 2..];
            let Some(close) = after.find(')') else { break };
            let target = after[..close].split('#').next().unwrap_or("");
            if !target.is_empty() && !target.contains(':') {
                found.push(PathMention {
                    line: n + 1,
                    path: target.to_string(),
                    link: true,
                });
            }
            rest = &after[close..];
        }
        let unlinked = strip_link_targets(line);
        for token in unlinked.split(|c: char| !path_char(c)) {
            let token = token.trim_end_matches(['.', ',']);
            if token.contains('/') && token.chars().any(|c| c.is_ascii_alphanumeric()) {
                found.push(PathMention {
                    line: n + 1,
                    path: token.to_string(),
                    link: false,
                });
            }
        }
    }
    found
}

/// `line` with the `(target)` of every Markdown link removed, and with URLs removed.
fn strip_link_targets(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(open) = rest.find("](") {
        out.push_str(&rest[..open + 1]);
        let after = &rest[open + 2..];
        match after.find(')') {
            Some(close) => rest = &after[close + 1..],
            None => {
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out.split_whitespace()
        .filter(|w| !w.contains("://"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Whether a path component stands for a value rather than a name: it holds three or more capital
/// letters in a row (`RUN`, `shuffle-SEED`, `ckpt-EPISODES.bin`) other than the usual file names,
/// a glob, an ellipsis or a brace.
pub fn is_placeholder(component: &str) -> bool {
    let stem = component.split('.').next().unwrap_or(component);
    if ["README", "CHANGELOG", "LICENSE", "CITATION"].contains(&stem) {
        return false;
    }
    let mut run = 0;
    for c in component.chars() {
        if "*…{}~".contains(c) {
            return true;
        }
        run = if c.is_ascii_uppercase() { run + 1 } else { 0 };
        if run >= 3 {
            return true;
        }
    }
    false
}

/// The Markdown the checks cover, relative to `root`: README.md, CHANGELOG.md, docs/*.md and every
/// `.md` under results/.
pub fn markdown_files(root: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = ["README.md", "CHANGELOG.md"]
        .iter()
        .map(PathBuf::from)
        .filter(|f| root.join(f).is_file())
        .collect();
    files.extend(md_under(root, Path::new("docs"), false));
    files.extend(md_under(root, Path::new("results"), true));
    files.sort();
    files
}

/// The `.md` files in `root/dir` (and below it when `deep`), relative to `root`.
fn md_under(root: &Path, dir: &Path, deep: bool) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(root.join(dir)) else {
        return Vec::new();
    };
    let mut files = Vec::new();
    for entry in entries.flatten() {
        let rel = dir.join(entry.file_name());
        if entry.path().is_dir() {
            if deep {
                files.extend(md_under(root, &rel, deep));
            }
        } else if rel.extension().is_some_and(|e| e == "md") {
            files.push(rel);
        }
    }
    files
}

/// One line per narrative phrase in the [`markdown_files`] of `root`: `FILE:LINE: "PHRASE"`.
pub fn narrative_in(root: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for file in markdown_files(root) {
        let text = std::fs::read_to_string(root.join(&file)).unwrap_or_default();
        for hit in narrative_hits(&text) {
            found.push(format!(
                "{}:{}: \"{}\"",
                file.display(),
                hit.line,
                hit.phrase
            ));
        }
    }
    found
}

/// One line per path that the [`markdown_files`] of `root` name and that does not exist:
/// `FILE:LINE: PATH (why)`. A link's target is relative to the file's folder; another path is
/// checked when it begins with a folder or file at the top of `root` (not `target` or `runs`), and
/// may be relative to `root` or to the file's folder, or when it begins with `./` or `../` and names
/// two or more components (relative to the file's folder). Paths with a placeholder
/// ([`is_placeholder`]) are not checked; an absolute path under /work, /home or /root (a path of
/// the machine a file was made on) is always reported.
pub fn missing_paths_in(root: &Path) -> Vec<String> {
    let top: Vec<String> = std::fs::read_dir(root)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| !n.starts_with('.') || n == ".ci")
                .filter(|n| n != "target" && n != "runs")
                .collect()
        })
        .unwrap_or_default();
    let mut missing = Vec::new();
    for file in markdown_files(root) {
        let text = std::fs::read_to_string(root.join(&file)).unwrap_or_default();
        let folder = root
            .join(&file)
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        for mention in path_mentions(&text) {
            if let Some(why) = path_problem(root, &folder, &top, &mention) {
                missing.push(format!(
                    "{}:{}: {} ({why})",
                    file.display(),
                    mention.line,
                    mention.path
                ));
            }
        }
    }
    missing
}

/// Why `mention`, in a file of `folder`, is not a path of the repository at `root`, if it is not.
fn path_problem(
    root: &Path,
    folder: &Path,
    top: &[String],
    mention: &PathMention,
) -> Option<&'static str> {
    let path = mention.path.as_str();
    if ["/work/", "/home/", "/root/"]
        .iter()
        .any(|p| path.starts_with(p))
    {
        return Some("a path of the machine the file was made on");
    }
    if path.starts_with('/') || path.split('/').any(is_placeholder) {
        return None;
    }
    let dotted = path.starts_with("./") || path.starts_with("../");
    let named = path
        .split('/')
        .filter(|c| !c.is_empty() && *c != "." && *c != "..")
        .count();
    if dotted && !mention.link && named < 2 {
        return None; // `./random`: a name written as a path, as examples do
    }
    let relative = mention.link || dotted;
    let first = path.split('/').next().unwrap_or("");
    if !relative && !top.iter().any(|t| t == first) {
        return None;
    }
    let candidates = if relative {
        vec![folder.join(path)]
    } else {
        vec![root.join(path), folder.join(path)]
    };
    let root = root.canonicalize().ok()?;
    let inside = |p: &PathBuf| p.canonicalize().is_ok_and(|p| p.starts_with(&root));
    if candidates.iter().any(inside) {
        None
    } else if candidates.iter().any(|p| p.exists()) {
        Some("outside the repository")
    } else {
        Some("no such file or folder")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phrases(text: &str) -> Vec<(usize, String)> {
        narrative_hits(text)
            .into_iter()
            .map(|h| (h.line, h.phrase))
            .collect()
    }

    #[test]
    fn a_planted_narrative_is_found_with_its_line() {
        let text = "# Speed\n\nMeasured in this Sitting on this\nmachine, as issue #7 asked;\n\
                    issues 8 and tonight’s build. Today's numbers.\n";
        assert_eq!(
            phrases(text),
            vec![
                (3, "sitting".to_string()),
                (3, "this machine".to_string()),
                (4, "issue 7".to_string()),
                (5, "issue 8".to_string()),
                (5, "tonight".to_string()),
                (5, "today's".to_string()),
            ]
        );
    }

    #[test]
    fn words_that_only_contain_a_narrative_word_are_not_narrative() {
        let text = "Possessions, the session_id field (`session.rs`), a babysitting agent,\n\
                    tissue 3, issue-free code, `issue 7` in code, PettingZoo #962.\n\
                    ```text\nthis machine\n```\n";
        assert_eq!(phrases(text), vec![]);
    }

    #[test]
    fn code_spans_keep_the_line_numbers_of_what_follows() {
        let text = "a `span\nover two lines` and\nthen yesterday";
        assert_eq!(phrases(text), vec![(3, "yesterday".to_string())]);
    }

    #[test]
    fn paths_are_found_in_prose_code_and_links() {
        let text = "See `common/src/env.rs`, [the reference](reference.md#s1) and\n\
                    results/paper/report.md. Not https://arxiv.org/abs/1805.06020 nor [x](https://a.b/c).";
        let got: Vec<(usize, String, bool)> = path_mentions(text)
            .into_iter()
            .map(|m| (m.line, m.path, m.link))
            .collect();
        assert_eq!(
            got,
            vec![
                (1, "reference.md".to_string(), true),
                (1, "common/src/env.rs".to_string(), false),
                (2, "results/paper/report.md".to_string(), false),
            ]
        );
    }

    #[test]
    fn placeholders_are_told_from_names() {
        for name in [
            "RUN",
            "shuffle-SEED",
            "ckpt-EPISODES.bin",
            "*.log",
            "ckpt-…",
            "{a,b}",
        ] {
            assert!(is_placeholder(name), "{name}");
        }
        for name in [
            "README.md",
            "CHANGELOG.md",
            "env.rs",
            "paper-60k",
            "h1",
            "A.md",
        ] {
            assert!(!is_placeholder(name), "{name}");
        }
    }
}
