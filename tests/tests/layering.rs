//! The workspace's modules form no circles, and `messages`' parts keep
//! their order (the vocabulary below the node contract below the radio
//! ends): a module that used its sibling's items while the sibling used its
//! own would be one part split in two files, and a lower part reaching up
//! would tie the vocabulary to what is built on it.
//!
//! Read from the sources as text: every `crate::` and `super::` path in
//! code (comments and doc links are not dependencies), tied to the sibling
//! modules it crosses between.
//!
//! And no product function runs over [`LONGEST`] lines unless the comment
//! above it says why it must be long: past that, a function is read as
//! several, and should be written as several.
//!
//! And each library declares public only the modules of its surface
//! ([`SURFACES`]): the rest are private, so the compiler sees their dead
//! code and a caller goes through what the crate chose to show.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The crates' `src` folders, from the workspace root.
const CRATES: [&str; 7] = [
    "messages/src",
    "messages/runtime/src",
    "fire-world/src",
    "base-station/src",
    "uav-agent/src",
    "launch/src",
    "tests/src",
];

/// `messages`' top-level modules, lowest first: each may use only those
/// before it.
const MESSAGES_ORDER: [&str; 5] = ["error", "model", "wire", "radio", "node"];

/// Each library's public modules: the namespaces users name by path (the
/// node cores, the command lines, the wire types, the algorithm steps
/// with their examples). Every other module is private, its items
/// re-exported at the crate's root where others use them.
const SURFACES: [(&str, &[&str]); 6] = [
    ("messages/src", &["model", "node", "radio", "wire"]),
    (
        "messages/runtime/src",
        &["net", "process", "radio", "router", "shell"],
    ),
    ("fire-world/src", &["cli", "log", "net", "node", "trace"]),
    (
        "base-station/src",
        &["cli", "cost", "kmeans", "net", "node", "share"],
    ),
    (
        "uav-agent/src",
        &[
            "agent",
            "artifact",
            "cache",
            "cli",
            "controllers",
            "net",
            "node",
            "rh",
            "solver",
            "spec",
            "synth",
            "verify",
            "watch",
        ],
    ),
    ("launch/src", &["cli", "invariants", "netns", "sim"]),
];

/// The modules a crate root declares `pub mod` (a `#[cfg]` before one
/// does not change it).
fn public_modules(lib: &str) -> Vec<String> {
    lib.lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .filter_map(|rest| rest.strip_suffix(';'))
        .map(str::to_string)
        .collect()
}

/// The most lines a product function has without saying why.
const LONGEST: usize = 100;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate sits in the workspace")
        .to_path_buf()
}

/// A module's path below its crate (`["radio", "link"]`) from its file.
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("below src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs");
    if !matches!(stem, "mod" | "lib") {
        parts.push(stem.to_string());
    }
    parts
}

/// The `.rs` files of a crate's library, and of its binaries if `bins`,
/// but those of its tests: a test may use whatever it tests.
fn files(dir: &Path, bins: bool, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        let bin = matches!(name.as_str(), "bin" | "main.rs");
        if p.is_dir() && name != "tests" && (bins || !bin) {
            files(&p, bins, out);
        } else if name.ends_with(".rs")
            && !matches!(name.as_str(), "tests.rs" | "test_util.rs")
            && (bins || !bin)
        {
            out.push(p);
        }
    }
}

/// A file's code before its test module (`#[cfg(test)] mod tests`).
fn product(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(l) = lines.next() {
        if l.trim() == "#[cfg(test)]"
            && lines
                .peek()
                .is_some_and(|n| n.trim_start().starts_with("mod "))
        {
            break;
        }
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// The code of a line: without its comment (a `//` outside a string).
fn code(line: &str) -> &str {
    let mut in_str = false;
    let b = line.as_bytes();
    for i in 0..b.len() {
        match b[i] {
            b'"' if i == 0 || b[i - 1] != b'\\' => in_str = !in_str,
            b'/' if !in_str && b.get(i + 1) == Some(&b'/') => return &line[..i],
            _ => {}
        }
    }
    line
}

fn ident(s: &str) -> (&str, &str) {
    let end = s
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    (&s[..end], &s[end..])
}

/// The module paths a `crate::`/`super::` path names, from just after its
/// `::` (`a::b::Item`, `{a, b::c}`): each path's leading lowercase parts.
fn paths_after(s: &str, out: &mut Vec<Vec<String>>) {
    let s = s.trim_start();
    if let Some(group) = s.strip_prefix('{') {
        let mut depth = 0;
        let mut start = 0;
        for (i, c) in group.char_indices() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => {
                    paths_after(&group[start..i], out);
                    return;
                }
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    paths_after(&group[start..i], out);
                    start = i + 1;
                }
                _ => {}
            }
        }
        return;
    }
    let mut parts = Vec::new();
    let mut rest = s;
    loop {
        let (id, after) = ident(rest);
        if id.is_empty() || !id.starts_with(|c: char| c.is_ascii_lowercase()) || id == "self" {
            break;
        }
        parts.push(id.to_string());
        match after.strip_prefix("::") {
            Some(more) if !more.starts_with('{') => rest = more,
            Some(more) => {
                let mut inner = Vec::new();
                paths_after(more, &mut inner);
                out.extend(inner.into_iter().map(|i| [parts.clone(), i].concat()));
                return;
            }
            None => break,
        }
    }
    out.push(parts);
}

/// Every module path that `module`'s file names, resolved from its crate.
fn uses(module: &[String], text: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    for line in text.lines() {
        let line = code(line);
        for (at, _) in line.match_indices("crate::") {
            // `fleet_tests::` or `$crate::` are not this crate's paths.
            let before = line[..at].chars().last();
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '$') {
                continue;
            }
            paths_after(&line[at + "crate::".len()..], &mut found);
        }
        for (at, _) in line.match_indices("super::") {
            let before = line[..at].chars().last();
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let mut base = module.to_vec();
            let mut rest = &line[at..];
            while let Some(r) = rest.strip_prefix("super::") {
                base.pop();
                rest = r;
            }
            let mut inner = Vec::new();
            paths_after(rest, &mut inner);
            found.extend(inner.into_iter().map(|i| [base.clone(), i].concat()));
        }
    }
    found
}

/// Per parent module, the uses between its children: `(from, to)`.
type Siblings = BTreeMap<Vec<String>, BTreeSet<(String, String)>>;

fn siblings(src: &Path) -> Siblings {
    let mut all = Vec::new();
    files(src, false, &mut all);
    let modules: BTreeSet<Vec<String>> = all.iter().map(|f| module_of(src, f)).collect();
    let mut edges = Siblings::new();
    for file in all {
        let module = module_of(src, &file);
        let text = std::fs::read_to_string(&file).expect("reading a source file");
        for mut target in uses(&module, &product(&text)) {
            // What is named is a module of the crate, or an item in one:
            // the longest module the path starts with.
            while !target.is_empty() && !modules.contains(&target) {
                target.pop();
            }
            let common = module
                .iter()
                .zip(&target)
                .take_while(|(a, b)| a == b)
                .count();
            if let (Some(a), Some(b)) = (module.get(common), target.get(common)) {
                edges
                    .entry(module[..common].to_vec())
                    .or_default()
                    .insert((a.clone(), b.clone()));
            }
        }
    }
    edges
}

/// A circle in a graph, if there is one.
fn circle(edges: &BTreeSet<(String, String)>) -> Option<Vec<String>> {
    fn visit<'a>(
        n: &'a str,
        edges: &'a BTreeSet<(String, String)>,
        path: &mut Vec<&'a str>,
        done: &mut BTreeSet<&'a str>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| *p == n) {
            return Some(path[i..].iter().map(|s| s.to_string()).collect());
        }
        if !done.insert(n) {
            return None;
        }
        path.push(n);
        for (_, to) in edges.iter().filter(|(from, _)| from == n) {
            if let Some(c) = visit(to, edges, path, done) {
                return Some(c);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    edges
        .iter()
        .find_map(|(from, _)| visit(from, edges, &mut Vec::new(), &mut done))
}

/// A file's functions over [`LONGEST`] lines (signature to closing brace)
/// whose comment above does not say why they are long: name, first line,
/// length.
fn long_functions(text: &str) -> Vec<(String, usize, usize)> {
    let product = product(text);
    let lines: Vec<&str> = product.lines().map(code).collect();
    let raw: Vec<&str> = text.lines().collect();
    let mut found = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let Some(name) = fn_name(lines[i]) else {
            i += 1;
            continue;
        };
        let (mut depth, mut opened, mut end) = (0i32, false, i);
        for (j, l) in lines.iter().enumerate().skip(i) {
            end = j;
            // Braces as characters ('{') are no blocks.
            let l = l.replace("'{'", "").replace("'}'", "");
            for c in l.chars() {
                match c {
                    '{' => (depth, opened) = (depth + 1, true),
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if (opened && depth <= 0) || (!opened && l.trim_end().ends_with(';')) {
                break;
            }
        }
        let len = end - i + 1;
        // The comment block just above (attributes skipped).
        let above = raw[..i]
            .iter()
            .rev()
            .map(|l| l.trim())
            .skip_while(|l| l.starts_with("#["))
            .take_while(|l| l.starts_with("//"))
            .any(|l| l.to_lowercase().contains("long"));
        if len > LONGEST && !above {
            found.push((name.to_string(), i + 1, len));
        }
        i = if opened { end + 1 } else { i + 1 };
    }
    found
}

/// The name of the function a line of code declares, if it does.
fn fn_name(line: &str) -> Option<&str> {
    let mut rest = line.trim_start();
    loop {
        let (word, after) = ident(rest);
        match word {
            "pub" | "async" | "const" | "unsafe" | "extern" => {
                rest = after.trim_start();
                // `pub(crate)`, `extern "C"`.
                if let Some(r) = rest.strip_prefix('(') {
                    rest = r.split_once(')')?.1.trim_start();
                } else if let Some(r) = rest.strip_prefix('"') {
                    rest = r.split_once('"')?.1.trim_start();
                }
            }
            "fn" => return Some(ident(after.trim_start()).0).filter(|n| !n.is_empty()),
            _ => return None,
        }
    }
}

#[test]
fn no_module_uses_a_sibling_that_uses_it() {
    let mut circles = Vec::new();
    for krate in CRATES {
        for (parent, edges) in siblings(&root().join(krate)) {
            if let Some(c) = circle(&edges) {
                circles.push(format!("{krate} {}: {}", parent.join("::"), c.join(" -> ")));
            }
        }
    }
    assert!(circles.is_empty(), "module circles: {circles:#?}");
}

#[test]
fn messages_parts_use_only_the_parts_below_them() {
    let edges = siblings(&root().join("messages/src"));
    let rank = |m: &str| MESSAGES_ORDER.iter().position(|o| *o == m);
    let mut upward = Vec::new();
    for (from, to) in edges.get(&Vec::new()).into_iter().flatten() {
        match (rank(from), rank(to)) {
            (Some(a), Some(b)) if a < b => upward.push(format!("{from} uses {to}")),
            (None, _) | (_, None) => upward.push(format!("{from} -> {to}: not in the order")),
            _ => {}
        }
    }
    assert!(upward.is_empty(), "messages reaches up: {upward:#?}");
}

#[test]
fn the_reader_finds_a_circle_and_an_upward_use() {
    // The checks above can fail: a module pair that uses each other, in
    // the ways code names modules.
    let a = vec!["radio".to_string(), "link".to_string()];
    let found = uses(
        &a,
        "use super::settings::{Radio, x::Y};\n// crate::node is a comment\nlet p = crate::node::process::push_flag;",
    );
    assert_eq!(
        found,
        vec![
            vec!["radio".to_string(), "settings".into()],
            vec!["radio".to_string(), "settings".into(), "x".into()],
            vec!["node".to_string(), "process".into(), "push_flag".into()],
        ]
    );
    let edges: BTreeSet<(String, String)> = [("link", "settings"), ("settings", "link")]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    assert_eq!(
        circle(&edges),
        Some(vec!["link".to_string(), "settings".into()])
    );
    let chain: BTreeSet<(String, String)> = [("a", "b"), ("b", "c")]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    assert_eq!(circle(&chain), None);
}

#[test]
fn each_library_makes_public_only_its_surface() {
    let mut off = Vec::new();
    for (src, surface) in SURFACES {
        let lib = std::fs::read_to_string(root().join(src).join("lib.rs")).expect("lib.rs reads");
        let public = public_modules(&lib);
        if public != surface {
            off.push(format!("{src}: pub mod {public:?}, surface {surface:?}"));
        }
    }
    assert!(
        off.is_empty(),
        "a module made public (or private) without a choice: {off:#?}"
    );
    // The reader sees both forms a module is declared in.
    assert_eq!(
        public_modules("pub mod a;\nmod b;\n#[cfg(feature = \"net\")]\npub mod c;\n"),
        ["a", "c"]
    );
}

#[test]
fn no_product_function_is_long_without_saying_why() {
    let mut long = Vec::new();
    for krate in CRATES {
        let mut paths = Vec::new();
        files(&root().join(krate), true, &mut paths);
        for p in paths {
            let text = std::fs::read_to_string(&p).expect("a source file reads");
            for (name, line, len) in long_functions(&text) {
                long.push(format!("{}:{line} {name}: {len} lines", p.display()));
            }
        }
    }
    assert!(long.is_empty(), "functions over {LONGEST} lines: {long:#?}");
}

#[test]
fn the_reader_measures_functions_and_reads_why() {
    // `short` is exactly LONGEST lines, `long` three more; `table` says why.
    let body = |n: usize| "    let x = '{';\n".repeat(n);
    let text = format!(
        "pub(crate) fn short() {{\n{}}}\nfn long(a: u8)\n    -> u8 {{\n{}}}\n\
         // Must be long: one table.\n#[allow(dead_code)]\nasync fn table() {{\n{}}}\n\
         fn declared();\n",
        body(LONGEST - 2),
        body(LONGEST),
        body(LONGEST + 5),
    );
    assert_eq!(
        long_functions(&text),
        vec![("long".to_string(), LONGEST + 1, LONGEST + 3)]
    );
    assert_eq!(fn_name("    pub(super) async fn go(x: u8) {"), Some("go"));
    assert_eq!(fn_name("let f = |x| x; // fn not"), None);
}
