//! The crates' modules form no import cycle: within each library crate of the
//! workspace, the graph "file A names an item of module B" (a `use` or a path
//! through `crate::`, `super::`, `self::` or a child module) has no circle.
//! A layer that names a layer above it (a light reaching back into the scene
//! that holds it) shows up here before it tangles the tree.
//!
//! The graph is read from the source text: comments and string literals are
//! dropped, then every path is resolved to the deepest module file it
//! reaches (`src/a/b.rs` or `src/a/b/mod.rs`). `mod x;` declarations are
//! ownership, not use, and are not edges; unit-test modules are left out; a
//! module naming one of its own ancestors (the items a `mod.rs` shares with
//! the files below it) is nesting, not an edge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A crate's modules: module path (`["scene", "world"]`) → file.
type Modules = BTreeMap<Vec<String>, PathBuf>;

fn collect(dir: &Path, prefix: &[String], out: &mut Modules) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).expect("read src").flatten().collect();
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let p = e.path();
        let name = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_owned();
        if p.is_dir() {
            let mut m = prefix.to_vec();
            m.push(name);
            if p.join("mod.rs").exists() {
                out.insert(m.clone(), p.join("mod.rs"));
            }
            collect(&p, &m, out);
        } else if p.extension().is_some_and(|x| x == "rs") && name != "mod" {
            let mut m = prefix.to_vec();
            if !(prefix.is_empty() && (name == "lib" || name == "main")) {
                m.push(name);
            }
            out.entry(m).or_insert(p);
        }
    }
}

/// The text with comments, string and char literals blanked out.
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'r'
            && matches!(b.get(i + 1), Some(b'"') | Some(b'#'))
            && (i == 0 || !is_ident(b[i - 1]))
        {
            // Raw string: r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push('r');
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && b[j + 1..].iter().take(hashes).filter(|&&c| c == b'#').count() == hashes {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            i += 3;
            out.push_str("' '");
        } else if b[i] == b'\'' && b.get(i + 1) == Some(&b'\\') {
            i += 2;
            while i < b.len() && b[i] != b'\'' {
                i += 1;
            }
            i += 1;
            out.push_str("' '");
        } else {
            let c = text[i..].chars().next().unwrap_or(' ');
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// Every path in `code`, as its segments (`crate::a::{b, c::d}` gives
/// `crate a b` and `crate a c d`), with whether it starts a line's `use`.
fn paths(code: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    // `use` trees, braces expanded.
    let mut rest = code;
    while let Some(k) = find_word(rest, "use") {
        let after = &rest[k + 3..];
        let end = after.find(';').unwrap_or(after.len());
        expand(&[], after[..end].trim(), &mut found);
        rest = &after[end..];
    }
    // Inline paths: `crate::x::y`, `super::x`, `self::x`.
    let b = code.as_bytes();
    for start in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(k) = code[from..].find(start) {
            let at = from + k;
            from = at + start.len();
            if at > 0 && (is_ident(b[at - 1]) || b[at - 1] == b':') {
                continue;
            }
            let mut end = at;
            while end < b.len() && (is_ident(b[end]) || b[end] == b':') {
                end += 1;
            }
            let segs: Vec<String> = code[at..end]
                .split("::")
                .filter(|s| !s.is_empty())
                .map(str::to_owned)
                .collect();
            found.push(segs);
        }
    }
    found
}

fn find_word(s: &str, w: &str) -> Option<usize> {
    let b = s.as_bytes();
    let mut from = 0;
    while let Some(k) = s[from..].find(w) {
        let at = from + k;
        let before = at == 0 || !is_ident(b[at - 1]);
        let after = b.get(at + w.len()).is_none_or(|c| c.is_ascii_whitespace());
        if before && after {
            return Some(at);
        }
        from = at + w.len();
    }
    None
}

/// Expands a `use` tree `t` under `prefix`.
fn expand(prefix: &[String], t: &str, out: &mut Vec<Vec<String>>) {
    let t = t.trim();
    if let Some(open) = t.find('{') {
        let head: Vec<String> = t[..open]
            .split("::")
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect();
        let mut p = prefix.to_vec();
        p.extend(head);
        let inner = &t[open + 1..t.rfind('}').unwrap_or(t.len())];
        let mut depth = 0;
        let mut piece = String::new();
        for c in inner.chars() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    expand(&p, &piece, out);
                    piece.clear();
                    continue;
                }
                _ => {}
            }
            piece.push(c);
        }
        expand(&p, &piece, out);
    } else if !t.is_empty() {
        let t = t.split(" as ").next().unwrap_or(t);
        let mut p = prefix.to_vec();
        p.extend(
            t.split("::")
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_owned),
        );
        out.push(p);
    }
}

/// The module that `path`, written in module `here`, names: the deepest
/// module file its segments reach.
fn resolve(modules: &Modules, here: &[String], path: &[String]) -> Option<Vec<String>> {
    let (mut base, rest): (Vec<String>, &[String]) = match path.first().map(String::as_str) {
        Some("crate") => (Vec::new(), &path[1..]),
        Some("self") => (here.to_vec(), &path[1..]),
        Some("super") => {
            let mut b = here.to_vec();
            let mut r = path;
            while r.first().map(String::as_str) == Some("super") {
                b.pop();
                r = &r[1..];
            }
            (b, r)
        }
        Some(first) => {
            let mut child = here.to_vec();
            child.push(first.to_owned());
            if !modules.contains_key(&child) {
                return None; // an external crate or a local item
            }
            (here.to_vec(), path)
        }
        None => return None,
    };
    for seg in rest {
        let mut next = base.clone();
        next.push(seg.clone());
        if modules.contains_key(&next) {
            base = next;
        } else {
            break;
        }
    }
    Some(base)
}

/// The circles of `graph`: its strongly connected components of more than one
/// module (Tarjan).
fn circles(graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct State<'a> {
        graph: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<&'a Vec<String>, usize>,
        low: BTreeMap<&'a Vec<String>, usize>,
        stack: Vec<&'a Vec<String>>,
        on: BTreeSet<&'a Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a Vec<String>) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on.insert(v);
        let graph = s.graph;
        for w in graph.get(v).into_iter().flatten() {
            let Some((w, _)) = graph.get_key_value(w) else {
                continue;
            };
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if s.on.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

/// The use graph of the crate whose sources are in `src`.
fn use_graph(src: &Path) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mut modules = Modules::new();
    collect(src, &[], &mut modules);
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (m, file) in &modules {
        let mut code = code_only(&std::fs::read_to_string(file).expect("read source"));
        // Unit tests (last in a file, as clippy keeps them) are not the
        // module's uses.
        if let Some(k) = code.find("#[cfg(test)]\nmod ") {
            code.truncate(k);
        }
        let edges = graph.entry(m.clone()).or_default();
        for p in paths(&code) {
            if let Some(target) = resolve(&modules, m, &p) {
                // A module may name what its ancestors define (the items a
                // `mod.rs` shares with the files below it); that is nesting,
                // not a use across the tree.
                if !m.starts_with(&target) {
                    edges.insert(target);
                }
            }
        }
    }
    graph
}

fn show(m: &[String]) -> String {
    if m.is_empty() {
        "(crate root)".into()
    } else {
        m.join("::")
    }
}

#[test]
fn no_library_crate_has_an_import_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates");
    let mut crates: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("crates/")
        .flatten()
        .map(|e| e.path().join("src"))
        .filter(|p| p.join("lib.rs").exists())
        .collect();
    crates.sort();
    assert!(crates.len() >= 4, "found only {crates:?}");
    let mut found = Vec::new();
    for src in &crates {
        let graph = use_graph(src);
        assert!(!graph.is_empty(), "{}: no modules read", src.display());
        for c in circles(&graph) {
            let names: Vec<String> = c.iter().map(|m| show(m)).collect();
            found.push(format!("{}: {}", src.display(), names.join(" ↔ ")));
        }
    }
    assert!(found.is_empty(), "import cycles:\n{}", found.join("\n"));
}

/// The checker finds a cycle that is there: a two-module crate whose modules
/// name each other, through `use` and through an inline path.
#[test]
fn the_checker_sees_a_planted_cycle() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path();
    std::fs::create_dir(src.join("a")).expect("mkdir");
    std::fs::write(src.join("lib.rs"), "pub mod a;\npub mod b;\n").expect("write");
    std::fs::write(
        src.join("a/mod.rs"),
        "pub mod inner;\nuse crate::b::{Thing, other::X};\n",
    )
    .expect("write");
    std::fs::write(
        src.join("a/inner.rs"),
        "// crate::b::Nothing in a comment\npub struct Y;\n",
    )
    .expect("write");
    std::fs::write(
        src.join("b.rs"),
        "pub fn f() -> crate::a::inner::Y { crate::a::inner::Y }\n",
    )
    .expect("write");
    let graph = use_graph(src);
    let a = vec!["a".to_owned()];
    let inner = vec!["a".to_owned(), "inner".to_owned()];
    let b = vec!["b".to_owned()];
    assert!(graph[&a].contains(&b), "{graph:?}");
    assert!(graph[&b].contains(&inner), "{graph:?}");
    assert!(!graph[&inner].contains(&b), "a comment is not a use: {graph:?}");
    assert!(
        circles(&graph).is_empty(),
        "a → b → a::inner is no circle: {graph:?}"
    );
    std::fs::write(src.join("a/inner.rs"), "use super::super::b::f;\npub struct Y;\n").expect("write");
    let graph = use_graph(src);
    assert_eq!(circles(&graph), vec![vec![inner, b]], "{graph:?}");
}
