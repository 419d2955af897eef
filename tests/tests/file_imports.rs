//! No import loops between the files of a crate: within every library of the workspace, the
//! files' `use` paths (and `crate::` / `super::` paths in code) form no cycle. A loop says two
//! files are one concern cut in two, or that a helper lives in the wrong file: move what both
//! need into a file below them. (Which crate may import which is `layers.rs`.)
//!
//! What counts as an import of a file: a path that names an item of it, resolved by the
//! module tree that `mod` declarations build from the crate root. A module's `pub use` of its
//! own descendants is its face, not a dependency, and is not counted; test modules
//! (`#[cfg(test)] mod ... { }`) are left out.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Removes comments and the contents of string and character literals, so that what is left
/// is code: paths inside a doc comment or a message are not imports.
fn strip(source: &str) -> String {
    let s: Vec<char> = source.chars().collect();
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while i < s.len() {
        let c = s[i];
        let next = s.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < s.len() && s[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < s.len() {
                if s[i] == '/' && s.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if s[i] == '*' && s.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if c == 'r'
            && (next == Some('"') || next == Some('#'))
            && !i.checked_sub(1).is_some_and(|p| is_ident(s[p]))
        {
            // A raw string: r"...", r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while s.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if s.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= s.len() {
                    break;
                }
                if s[j] == '"' && (0..hashes).all(|h| s.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if c == '"' {
            i += 1;
            while i < s.len() && s[i] != '"' {
                i += if s[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == '\'' {
            // A character literal ('x', '\n', '\u{..}') or a lifetime ('a).
            if next == Some('\\') {
                i += 2;
                while i < s.len() && s[i] != '\'' {
                    i += 1;
                }
                i += 1;
                out.push_str("' '");
            } else if s.get(i + 2) == Some(&'\'') {
                i += 3;
                out.push_str("' '");
            } else {
                out.push(c);
                i += 1;
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The code split into identifiers and single punctuation characters (`::` kept whole).
fn tokens(code: &str) -> Vec<String> {
    let c: Vec<char> = code.chars().collect();
    let mut t = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_whitespace() {
            i += 1;
        } else if is_ident(c[i]) {
            let start = i;
            while i < c.len() && is_ident(c[i]) {
                i += 1;
            }
            t.push(c[start..i].iter().collect());
        } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
            t.push("::".into());
            i += 2;
        } else {
            t.push(c[i].to_string());
            i += 1;
        }
    }
    t
}

/// Drops `#[cfg(test)] mod NAME { ... }` blocks from the tokens.
fn without_test_modules(t: Vec<String>) -> Vec<String> {
    let cfg_test = ["#", "[", "cfg", "(", "test", ")", "]"];
    let mut out = Vec::with_capacity(t.len());
    let mut i = 0;
    while i < t.len() {
        let is_attr =
            t.len() >= i + cfg_test.len() && (0..cfg_test.len()).all(|k| t[i + k] == cfg_test[k]);
        let j = i + cfg_test.len();
        if is_attr
            && t.get(j).map(String::as_str) == Some("mod")
            && t.get(j + 2).map(String::as_str) == Some("{")
        {
            let mut depth = 0;
            let mut k = j + 2;
            while k < t.len() {
                match t[k].as_str() {
                    "{" => depth += 1,
                    "}" => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    _ => {}
                }
                k += 1;
            }
            i = k + 1;
        } else {
            out.push(t[i].clone());
            i += 1;
        }
    }
    out
}

/// The paths of one use tree starting at `t[*i]`, each as its segments (an alias or glob
/// ends the path at the segment before it).
fn use_tree(t: &[String], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let mut path = prefix;
    loop {
        match t.get(*i).map(String::as_str) {
            Some("{") => {
                *i += 1;
                loop {
                    if t.get(*i).map(String::as_str) == Some("}") {
                        *i += 1;
                        break;
                    }
                    use_tree(t, i, path.clone(), out);
                    match t.get(*i).map(String::as_str) {
                        Some(",") => *i += 1,
                        Some("}") => {}
                        _ => return,
                    }
                }
                return;
            }
            Some("*") => {
                *i += 1;
                out.push(path);
                return;
            }
            Some(s) if s.chars().all(is_ident) => {
                path.push(s.to_owned());
                *i += 1;
                match t.get(*i).map(String::as_str) {
                    Some("::") => *i += 1,
                    Some("as") => {
                        *i += 2;
                        out.push(path);
                        return;
                    }
                    _ => {
                        out.push(path);
                        return;
                    }
                }
            }
            _ => return,
        }
    }
}

/// One file of a crate's module tree.
struct ModuleFile {
    /// Its module path from the crate root (empty for the root).
    path: Vec<String>,
    /// The file, for the message.
    file: PathBuf,
    /// Its code's tokens, test modules left out.
    tokens: Vec<String>,
    /// The child modules it declares (`mod NAME;`).
    children: Vec<String>,
}

/// Reads the module tree of the crate whose root is `root` (lib.rs).
fn module_tree(root: &Path) -> Vec<ModuleFile> {
    let mut files = Vec::new();
    let mut todo = vec![(Vec::<String>::new(), root.to_path_buf())];
    while let Some((path, file)) = todo.pop() {
        let source =
            std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let tokens = without_test_modules(tokens(&strip(&source)));
        // A module's children live beside it (lib.rs, mod.rs) or in a folder of its name.
        let dir = match file.file_name().and_then(|n| n.to_str()) {
            Some("lib.rs" | "mod.rs" | "main.rs") => file.parent().unwrap().to_path_buf(),
            _ => file.with_extension(""),
        };
        let mut children = Vec::new();
        for k in 0..tokens.len().saturating_sub(2) {
            if tokens[k] == "mod" && tokens[k + 2] == ";" {
                let name = tokens[k + 1].clone();
                let flat = dir.join(format!("{name}.rs"));
                let nested = dir.join(&name).join("mod.rs");
                let child = if flat.exists() { flat } else { nested };
                assert!(
                    child.exists(),
                    "{}: `mod {name};` has no file",
                    file.display()
                );
                let mut child_path = path.clone();
                child_path.push(name.clone());
                todo.push((child_path, child));
                children.push(name);
            }
        }
        files.push(ModuleFile {
            path,
            file,
            tokens,
            children,
        });
    }
    files
}

/// The modules each module's code names (absolute module paths), `pub use` of its own
/// descendants left out.
fn imports(files: &[ModuleFile]) -> Vec<BTreeSet<Vec<String>>> {
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| f.path.clone()).collect();
    let resolve = |m: &ModuleFile, segments: &[String]| -> Option<Vec<String>> {
        let mut abs: Vec<String> = match segments.first()?.as_str() {
            "crate" => Vec::new(),
            "self" => m.path.clone(),
            "super" => {
                let mut p = m.path.clone();
                let mut k = 0;
                while segments.get(k).map(String::as_str) == Some("super") {
                    p.pop()?;
                    k += 1;
                }
                p.extend(segments[k..].iter().cloned());
                return longest_module(&modules, &p);
            }
            first if m.children.iter().any(|c| c == first) => {
                let mut p = m.path.clone();
                p.push(first.to_owned());
                p
            }
            _ => return None,
        };
        abs.extend(
            segments[1..]
                .iter()
                .take_while(|s| s.as_str() != "super" && s.as_str() != "self")
                .cloned(),
        );
        longest_module(&modules, &abs)
    };
    files
        .iter()
        .map(|m| {
            let t = &m.tokens;
            let mut named = BTreeSet::new();
            let mut i = 0;
            while i < t.len() {
                let starts_use = t[i] == "use" && !(i > 0 && t[i - 1] == "::");
                if starts_use {
                    let public = i > 0 && (t[i - 1] == "pub" || t[i - 1] == ")");
                    i += 1;
                    let mut paths = Vec::new();
                    use_tree(t, &mut i, Vec::new(), &mut paths);
                    for p in paths {
                        if let Some(target) = resolve(m, &p) {
                            let re_export =
                                public && target.starts_with(&m.path) && target != m.path;
                            if !re_export {
                                named.insert(target);
                            }
                        }
                    }
                } else if (matches!(t[i].as_str(), "crate" | "super" | "self")
                    || m.children.contains(&t[i]))
                    && t.get(i + 1).map(String::as_str) == Some("::")
                    && !(i > 0 && t[i - 1] == "::")
                {
                    let mut p = vec![t[i].clone()];
                    let mut k = i + 2;
                    while k < t.len() && t[k].chars().all(is_ident) {
                        p.push(t[k].clone());
                        if t.get(k + 1).map(String::as_str) != Some("::") {
                            break;
                        }
                        k += 2;
                    }
                    if let Some(target) = resolve(m, &p) {
                        named.insert(target);
                    }
                    i = k + 1;
                    continue;
                } else {
                    i += 1;
                }
            }
            // A folder's root module is the folder's own namespace: its descendants may name
            // what it defines (`super::Scorer`), as a method's body names its type. Loops
            // through siblings and other folders are what this test is for.
            named.retain(|target| !m.path.starts_with(target));
            named
        })
        .collect()
}

/// The longest prefix of `path` that is a module of the tree.
fn longest_module(modules: &BTreeSet<Vec<String>>, path: &[String]) -> Option<Vec<String>> {
    (0..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|p| modules.contains(p))
}

/// Every cycle's files, by the strongly connected components of the import graph (Tarjan).
fn cycles(edges: &[BTreeSet<usize>]) -> Vec<Vec<usize>> {
    struct State<'a> {
        edges: &'a [BTreeSet<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        found: Vec<Vec<usize>>,
    }
    fn visit(s: &mut State<'_>, v: usize) {
        s.index[v] = Some(s.next);
        s.low[v] = s.next;
        s.next += 1;
        s.stack.push(v);
        s.on_stack[v] = true;
        for &w in s.edges[v].iter() {
            match s.index[w] {
                None => {
                    visit(s, w);
                    s.low[v] = s.low[v].min(s.low[w]);
                }
                Some(iw) if s.on_stack[w] => s.low[v] = s.low[v].min(iw),
                _ => {}
            }
        }
        if Some(s.low[v]) == s.index[v] {
            let mut component = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack[w] = false;
                component.push(w);
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort_unstable();
                s.found.push(component);
            }
        }
    }
    let n = edges.len();
    let mut s = State {
        edges,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        next: 0,
        found: Vec::new(),
    };
    for v in 0..n {
        if s.index[v].is_none() {
            visit(&mut s, v);
        }
    }
    s.found
}

/// The loops among the files of the crate rooted at `root`, each as its files and what ties
/// them; empty when there is none.
fn loops_of(root: &Path) -> Vec<String> {
    let files = module_tree(root);
    let named = imports(&files);
    let at: BTreeMap<&Vec<String>, usize> = files
        .iter()
        .enumerate()
        .map(|(i, f)| (&f.path, i))
        .collect();
    let edges: Vec<BTreeSet<usize>> = named
        .iter()
        .map(|ms| ms.iter().map(|m| at[m]).collect())
        .collect();
    cycles(&edges)
        .into_iter()
        .map(|c| {
            let ties: Vec<String> = c
                .iter()
                .flat_map(|&a| {
                    let (files, edges, c) = (&files, &edges, &c);
                    edges[a].iter().filter(|b| c.contains(b)).map(move |&b| {
                        format!("{} -> {}", files[a].file.display(), files[b].file.display())
                    })
                })
                .collect();
            ties.join(", ")
        })
        .collect()
}

/// Every library target of the workspace: (package, its root file).
fn libraries() -> Vec<(String, PathBuf)> {
    let metadata = sabir_e2e::workspace_metadata();
    let mut libs = Vec::new();
    for package in metadata["packages"].as_array().unwrap() {
        for target in package["targets"].as_array().unwrap() {
            let kinds = target["kind"].as_array().unwrap();
            if kinds.iter().any(|k| k == "lib") {
                libs.push((
                    package["name"].as_str().unwrap().to_owned(),
                    PathBuf::from(target["src_path"].as_str().unwrap()),
                ));
            }
        }
    }
    libs
}

#[test]
fn no_file_of_a_library_imports_itself_through_others() {
    let libs = libraries();
    assert!(libs.len() >= 10, "the workspace's libraries: {libs:?}");
    let mut wrong = Vec::new();
    for (name, root) in &libs {
        assert!(
            module_tree(root).len() > 1 || name == "sabir-daemon-kit",
            "{name}: no modules read from {}",
            root.display()
        );
        for l in loops_of(root) {
            wrong.push(format!("{name}: {l}"));
        }
    }
    assert!(
        wrong.is_empty(),
        "files that import each other in a loop:\n{}",
        wrong.join("\n")
    );
}

/// The check itself finds a loop: a crate of three files where `b` and `c` import each other
/// (one through a `use` group, one through a path in code), and `a` re-exports `b` and
/// names it from code without being named back.
#[test]
fn a_loop_between_two_files_is_found_and_a_face_is_not_one() {
    let dir = std::env::temp_dir().join(format!("sabir-file-imports-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(
        dir.join("lib.rs"),
        "//! use crate::a::b; in a comment is no import\npub mod a;\npub use a::b::Thing;\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("a/mod.rs"),
        "pub mod b;\npub mod c;\npub use b::Thing;\npub fn f() -> u32 { b::g() + \"crate::a::c\".len() as u32 }\n\
         #[cfg(test)]\nmod tests { use super::super::a; }\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("a/b.rs"),
        "use crate::{a::c::{self, h}, Thing as _};\npub struct Thing;\npub fn g() -> u32 { h() }\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("a/c.rs"),
        "pub fn h() -> u32 { let _ = '\"'; super::b::g() }\n",
    )
    .unwrap();
    let loops = loops_of(&dir.join("lib.rs"));
    assert_eq!(loops.len(), 1, "{loops:?}");
    assert!(
        loops[0].contains("a/b.rs -> ")
            && loops[0].contains("a/c.rs -> ")
            && !loops[0].contains("mod.rs"),
        "{loops:?}"
    );
    // Without the import back, no loop.
    std::fs::write(dir.join("a/c.rs"), "pub fn h() -> u32 { 1 }\n").unwrap();
    assert!(loops_of(&dir.join("lib.rs")).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
