//! The architecture's rules, read from the sources (docs/ARCHITECTURE.md):
//! no crate's top-level modules depend on each other in a cycle, and no
//! function of the loops runs over 80 lines unless a `// long: <why>`
//! comment above it says why.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::util::root;

/// The workspace's crates, by folder.
const CRATES: [&str; 9] = [
    "core",
    "verify",
    "runtime",
    "plant-proc",
    "controller-proc",
    "plot",
    "bench",
    "cli",
    "bridge",
];

/// The loops: the one plant loop, its processes and the controller's.
const LOOPS: [&str; 6] = [
    "runtime/src/plant_loop",
    "runtime/src/plant_process.rs",
    "runtime/src/shell.rs",
    "runtime/src/engine.rs",
    "runtime/src/replay.rs",
    "controller-proc/src",
];

fn rust_files(p: &Path) -> Vec<PathBuf> {
    if p.is_file() {
        return vec![p.to_path_buf()];
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())) {
        let path = e.unwrap().path();
        if path.is_dir() {
            out.extend(rust_files(&path));
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// A file's code: its tests cut off, each line's `//` comment dropped.
fn code_of(text: &str) -> Vec<String> {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .map(|l| l.split("//").next().unwrap_or("").to_string())
        .collect()
}

/// The modules `code` names through `crate::` (`crate::a::b`,
/// `crate::{a, b::{C}, D}` over any number of lines; the names the root
/// re-exports map to their module through `exports`).
fn named(code: &str, exports: &BTreeMap<String, String>) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        let names: Vec<&str> = if let Some(group) = rest.strip_prefix('{') {
            // The group's top-level items, up to its closing brace.
            let (mut depth, mut start, mut items) = (0usize, 0usize, Vec::new());
            for (j, ch) in group.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        items.push(&group[start..j]);
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        items.push(&group[start..j]);
                        start = j + 1;
                    }
                    _ => {}
                }
            }
            items.into_iter().map(str::trim).collect()
        } else {
            vec![rest]
        };
        for n in names {
            let ident: String = n
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if let Some(m) = exports.get(&ident) {
                out.push(m.clone());
            } else if ident.chars().next().is_some_and(|c| c.is_lowercase()) {
                out.push(ident);
            }
        }
    }
    out
}

/// `pub use module::Name;` at a crate's root: the names it re-exports.
fn root_exports(src: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for f in ["lib.rs", "main.rs"] {
        let Ok(text) = std::fs::read_to_string(src.join(f)) else {
            continue;
        };
        for l in code_of(&text) {
            let Some(u) = l.trim().strip_prefix("pub use ") else {
                continue;
            };
            let Some((m, names)) = u.trim_end_matches(';').split_once("::") else {
                continue;
            };
            for n in names.trim_matches(|c| c == '{' || c == '}').split(',') {
                out.insert(n.trim().to_string(), m.trim().to_string());
            }
        }
    }
    out
}

/// Top-level module -> the crate's other top-level modules it names.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let exports = root_exports(src);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in rust_files(src) {
        let rel = f.strip_prefix(src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let deps = g.entry(top.clone()).or_default();
        // One string: a grouped import may span lines.
        let code = code_of(&text).join("\n");
        deps.extend(named(&code, &exports).into_iter().filter(|m| *m != top));
    }
    let modules: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| modules.contains(d));
    }
    g
}

/// A cycle of `g`, as the path that closes it, if there is one.
fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        g: &BTreeMap<String, BTreeSet<String>>,
        v: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == v) {
            let mut c = path[i..].to_vec();
            c.push(v.to_string());
            return Some(c);
        }
        if done.contains(v) {
            return None;
        }
        path.push(v.to_string());
        for w in g.get(v).into_iter().flatten() {
            if let Some(c) = visit(g, w, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(v.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for v in g.keys() {
        if let Some(c) = visit(g, v, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_crate_has_a_cycle_between_its_modules() {
    // The detector itself: a cycle through a grouped import is found.
    let exports = BTreeMap::from([("Scenario".to_string(), "scenario".to_string())]);
    assert_eq!(
        named(
            "use crate::{exit, Mode, Scenario}; x(crate::rows::csv)",
            &exports
        ),
        ["exit", "scenario", "rows"]
    );
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.insert("a".into(), ["b".into()].into());
    g.insert("b".into(), ["c".into()].into());
    g.insert("c".into(), ["a".into()].into());
    assert_eq!(cycle(&g).map(|c| c.len()), Some(4));
    g.get_mut("c").unwrap().clear();
    assert_eq!(cycle(&g), None);

    for c in CRATES {
        let g = module_graph(&root().join(c).join("src"));
        if let Some(cyc) = cycle(&g) {
            panic!("{c}: modules in a cycle: {}", cyc.join(" -> "));
        }
        if c == "runtime" {
            // Not vacuous: the runtime's modules do name each other.
            let edges: usize = g.values().map(|d| d.len()).sum();
            assert!(
                g.len() > 20 && edges > 60,
                "{} modules, {edges} edges",
                g.len()
            );
        }
    }
}

/// Functions of `text` as (name, first line, lines), braces counted.
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines = code_of(text);
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let t = lines[i].trim_start();
        let t = match t.strip_prefix("pub(") {
            Some(r) => r.split_once(") ").map_or(t, |(_, r)| r),
            None => t.strip_prefix("pub ").unwrap_or(t),
        };
        let t = t.strip_prefix("const ").unwrap_or(t);
        let t = t.strip_prefix("async ").unwrap_or(t);
        let t = t.strip_prefix("unsafe ").unwrap_or(t);
        let Some(rest) = t.strip_prefix("fn ") else {
            i += 1;
            continue;
        };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let (mut depth, mut open, mut j) = (0i64, false, i);
        while j < lines.len() {
            for ch in lines[j].chars() {
                match ch {
                    '{' => {
                        depth += 1;
                        open = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if (open && depth == 0) || (!open && lines[j].trim_end().ends_with(';')) {
                break;
            }
            j += 1;
        }
        out.push((name, i + 1, j - i + 1));
        i = j + 1;
    }
    out
}

#[test]
fn no_function_of_the_loops_runs_over_80_lines_without_saying_why() {
    let long = format!(
        "fn big() {{\n{}}}\nfn small() {{ x }}\n",
        "    x();\n".repeat(100)
    );
    let f = functions(&long);
    assert_eq!(f.len(), 2);
    assert_eq!((f[0].0.as_str(), f[0].2), ("big", 102));
    assert_eq!((f[1].0.as_str(), f[1].2), ("small", 1));

    let mut seen = 0;
    for d in LOOPS {
        for file in rust_files(&root().join(d)) {
            let text = std::fs::read_to_string(&file).unwrap();
            let raw: Vec<&str> = text.lines().collect();
            for (name, line, len) in functions(&text) {
                seen += 1;
                if len <= 80 {
                    continue;
                }
                // A comment just above says why: `// long: <why>`.
                let above = &raw[line.saturating_sub(6)..line - 1];
                assert!(
                    above.iter().any(|l| l.trim_start().starts_with("// long:")),
                    "{}:{line}: fn {name} is {len} lines, with no `// long: <why>` above it",
                    file.display()
                );
            }
        }
    }
    assert!(seen > 50, "only {seen} functions found in the loops");
}
