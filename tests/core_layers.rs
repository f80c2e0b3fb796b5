//! The physics core depends on nothing above it: no file of `math`, `particles`, `materials`,
//! `contact/`, `walls/`, `neighbors`, `integrator`, `world/` or `parallel` names a crate module
//! outside the core (the configuration, the scenario, the edges), nor the configuration's
//! error. The conversions from the configuration live with the configuration.

use std::path::{Path, PathBuf};

/// The core's modules: a file `src/NAME.rs` or a folder `src/NAME/`.
const CORE: [&str; 9] = [
    "math",
    "particles",
    "materials",
    "contact",
    "walls",
    "neighbors",
    "integrator",
    "world",
    "parallel",
];

/// What the core may name through `crate::` besides itself: the error types and the root's
/// re-exports of `math`.
const BELOW: [&str; 4] = ["error", "vec3", "Real", "Vector3"];

fn rust_files(path: &Path, into: &mut Vec<PathBuf>) {
    if path.is_dir() {
        for entry in std::fs::read_dir(path).unwrap() {
            rust_files(&entry.unwrap().path(), into);
        }
    } else if path.is_file() && path.extension().is_some_and(|e| e == "rs") {
        into.push(path.to_path_buf());
    }
}

/// Every module named right after `crate::` in `code`, including each of a `crate::{a, b::c}`
/// group.
fn crate_paths(code: &str) -> Vec<String> {
    let mut names = Vec::new();
    for (at, _) in code.match_indices("crate::") {
        let rest = &code[at + "crate::".len()..];
        let heads: Vec<&str> = match rest.strip_prefix('{') {
            Some(group) => group[..group.find('}').unwrap_or(group.len())]
                .split(',')
                .collect(),
            None => vec![rest],
        };
        for head in heads {
            let name: String = head
                .trim_start()
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                names.push(name);
            }
        }
    }
    names
}

/// The file's code without its comments (a doc link is not a dependency).
fn code_of(text: &str) -> String {
    text.lines()
        .map(|line| match line.find("//") {
            Some(at) => &line[..at],
            None => line,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn the_physics_core_names_nothing_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    for module in CORE {
        let (file, folder) = (src.join(format!("{module}.rs")), src.join(module));
        assert!(
            file.is_file() || folder.is_dir(),
            "core module {module} is neither src/{module}.rs nor src/{module}/"
        );
        rust_files(&file, &mut files);
        rust_files(&folder, &mut files);
    }
    assert!(
        files.iter().any(|f| f.ends_with("world/team.rs")),
        "{files:?}"
    );
    let mut offences = Vec::new();
    for file in &files {
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        let shown = file.strip_prefix(&src).unwrap().display().to_string();
        for name in crate_paths(&code) {
            if !CORE.contains(&name.as_str()) && !BELOW.contains(&name.as_str()) {
                offences.push(format!("src/{shown} names crate::{name}"));
            }
        }
        if code.contains("ConfigError") {
            offences.push(format!(
                "src/{shown} names ConfigError (the core's errors are its own)"
            ));
        }
    }
    assert!(
        offences.is_empty(),
        "the physics core must not depend on the layers above it:\n{}",
        offences.join("\n")
    );
}

#[test]
fn the_scan_sees_grouped_and_nested_paths() {
    let code = "use crate::config::Config;\nuse crate::{math::Real, scenario::silo};\n";
    assert_eq!(crate_paths(code), ["config", "math", "scenario"]);
    assert_eq!(code_of("let a = 1; // crate::config"), "let a = 1; ");
}

/// The sizes the house keeps (issue #17): a function past this many lines, or a file past
/// [`MAX_FILE_LINES`], usually holds two ideas.
const MAX_FUNCTION_LINES: usize = 150;
const MAX_FILE_LINES: usize = 900;

/// `text` with its comments, string and character literals blanked (newlines kept), so that
/// every brace left is the code's.
fn blank_literals(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let at = |i: usize, s: &str| s.chars().enumerate().all(|(k, x)| c.get(i + k) == Some(&x));
    let ident = |i: usize| i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_');
    let mut out: Vec<char> = Vec::with_capacity(c.len());
    let mut i = 0;
    while i < c.len() {
        let end = if at(i, "//") {
            (i..c.len()).find(|&j| c[j] == '\n').unwrap_or(c.len())
        } else if at(i, "/*") {
            let (mut depth, mut j) = (0usize, i);
            while j < c.len() {
                if at(j, "/*") {
                    depth += 1;
                    j += 2;
                } else if at(j, "*/") {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            j
        } else if (c[i] == 'r' || (c[i] == 'b' && c.get(i + 1) == Some(&'r'))) && !ident(i) && {
            let r = if c[i] == 'b' { i + 1 } else { i };
            let hashes = (r + 1..c.len()).take_while(|&j| c[j] == '#').count();
            c.get(r + 1 + hashes) == Some(&'"')
        } {
            let r = if c[i] == 'b' { i + 1 } else { i };
            let hashes = (r + 1..c.len()).take_while(|&j| c[j] == '#').count();
            let close: String = std::iter::once('"')
                .chain(std::iter::repeat_n('#', hashes))
                .collect();
            let from = r + 2 + hashes;
            (from..c.len())
                .find(|&j| at(j, &close))
                .map_or(c.len(), |j| j + close.len())
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            (j + 1).min(c.len())
        } else if c[i] == '\'' && c.get(i + 1) == Some(&'\\') {
            // An escaped character: '\n', '\'', '\u{7f}'.
            (i + 3..c.len())
                .find(|&j| c[j] == '\'')
                .map_or(c.len(), |j| j + 1)
        } else if c[i] == '\'' && c.get(i + 2) == Some(&'\'') {
            i + 3
        } else {
            out.push(c[i]);
            i += 1;
            continue;
        };
        out.extend(
            c[i..end]
                .iter()
                .map(|&x| if x == '\n' { '\n' } else { ' ' }),
        );
        i = end;
    }
    out.into_iter().collect()
}

/// The name of the function a line declares, if it does (`pub(crate) const unsafe fn f`).
fn declared_function(line: &str) -> Option<&str> {
    let mut rest = line.trim_start();
    if let Some(after) = rest.strip_prefix("pub") {
        rest = match after.trim_start().strip_prefix('(') {
            Some(scope) => &scope[scope.find(')')? + 1..],
            None => after,
        }
        .trim_start();
    }
    for qualifier in ["default ", "const ", "async ", "unsafe ", "extern "] {
        if let Some(after) = rest.strip_prefix(qualifier) {
            rest = after.trim_start();
        }
    }
    let name = rest.strip_prefix("fn ")?.trim_start();
    let end = name
        .find(|ch: char| !(ch.is_alphanumeric() || ch == '_'))
        .unwrap_or(name.len());
    (end > 0).then(|| &name[..end])
}

/// Every function with a body in `text`: (name, first line, lines from its declaration to
/// its closing brace).
fn function_lengths(text: &str) -> Vec<(String, usize, usize)> {
    let code = blank_literals(text);
    let starts: Vec<usize> = std::iter::once(0)
        .chain(code.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    let bytes = code.as_bytes();
    let mut found = Vec::new();
    for (line_index, &start) in starts.iter().enumerate() {
        let line = code[start..].lines().next().unwrap_or("");
        let Some(name) = declared_function(line) else {
            continue;
        };
        // The body's brace: the first `{` outside the signature's parentheses and brackets,
        // unless a `;` ends a bodiless declaration first.
        let mut depth = 0i32;
        let mut open = None;
        for (i, &b) in bytes.iter().enumerate().skip(start) {
            match b {
                b'(' | b'[' => depth += 1,
                b')' | b']' => depth -= 1,
                b';' if depth == 0 => break,
                b'{' if depth == 0 => {
                    open = Some(i);
                    break;
                }
                _ => {}
            }
        }
        let Some(open) = open else { continue };
        let mut braces = 0i32;
        let mut close = bytes.len();
        for (i, &b) in bytes.iter().enumerate().skip(open) {
            match b {
                b'{' => braces += 1,
                b'}' => {
                    braces -= 1;
                    if braces == 0 {
                        close = i;
                        break;
                    }
                }
                _ => {}
            }
        }
        let last_line = starts.partition_point(|&s| s <= close) - 1;
        found.push((name.to_string(), line_index + 1, last_line - line_index + 1));
    }
    found
}

#[test]
fn no_file_or_function_in_src_is_over_the_house_sizes() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut offences = Vec::new();
    for file in &files {
        let shown = file.strip_prefix(&src).unwrap().display().to_string();
        let text = std::fs::read_to_string(file).unwrap();
        let lines = text.lines().count();
        if lines > MAX_FILE_LINES {
            offences.push(format!(
                "src/{shown}: {lines} lines (at most {MAX_FILE_LINES})"
            ));
        }
        for (name, line, length) in function_lengths(&text) {
            if length > MAX_FUNCTION_LINES {
                offences.push(format!(
                    "src/{shown}:{line}: fn {name} has {length} lines (at most {MAX_FUNCTION_LINES})"
                ));
            }
        }
    }
    assert!(
        offences.is_empty(),
        "split along the seams (docs/architecture.md):\n{}",
        offences.join("\n")
    );
}

#[test]
fn the_size_scan_counts_bodies_not_braces_in_literals() {
    let code = r##"
pub(crate) fn one(a: [u8; 2]) -> usize {
    let s = "}}}"; // }
    let c = '}';
    let r = r#"{"#;
    /* { */
    a.len()
}

trait T {
    fn bodiless(&self);
    fn with_body<'a>(&'a self) -> &'a str {
        "{"
    }
}
"##;
    let found = function_lengths(code);
    assert_eq!(
        found,
        [("one".to_string(), 2, 7), ("with_body".to_string(), 12, 3)]
    );
    assert_eq!(
        declared_function("    pub async unsafe fn go() {"),
        Some("go")
    );
    assert_eq!(declared_function("    let fn_name = 1;"), None);
}
