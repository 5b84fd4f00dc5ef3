//! The library's modules depend on each other one way: no import circle (issue 14), down
//! to the modules inside modules (issue 43: `codec/lattice` -> `codec/fitted` ->
//! `codec/corrections` -> `codec/lattice` was one). Every file is a module (`a/b.rs` and
//! `a/b/mod.rs` are `a/b`); its dependencies, outside comments and its test section, are
//! the deepest modules its `crate::…` paths name, the modules its `super::…` paths name
//! from its parent, and, in a `mod.rs`, the child modules it calls by name.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Every module (file) of the library's source, without its test section.
fn modules() -> BTreeMap<String, String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut found = BTreeMap::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let rel = path
                .strip_prefix(&src)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            if !rel.ends_with(".rs") || rel == "lib.rs" || rel.starts_with("tests/") {
                continue;
            }
            let name = rel.trim_end_matches(".rs");
            let name = name.strip_suffix("/mod").unwrap_or(name).to_string();
            let text = std::fs::read_to_string(&path).unwrap();
            let end = [
                "#[cfg(test)]\nmod tests",
                "#[cfg(test)]\npub(crate) mod tests",
            ]
            .iter()
            .filter_map(|m| text.find(m))
            .min()
            .unwrap_or(text.len());
            found.insert(name, text[..end].to_string());
        }
    }
    found
}

/// The path segments after `at` in `line`: `a::b::c` of `crate::a::b::c::Item`.
fn segments(rest: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut s = rest;
    loop {
        let name: String = s
            .chars()
            .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
            .collect();
        if name.is_empty() {
            break;
        }
        s = &s[name.len()..];
        out.push(name);
        match s.strip_prefix("::") {
            Some(next) => s = next,
            None => break,
        }
    }
    out
}

/// Module -> the modules it depends on.
fn dependencies() -> BTreeMap<String, BTreeSet<String>> {
    let found = modules();
    // The deepest module that `parts` names.
    let deepest = |parts: &[String]| {
        (1..=parts.len())
            .rev()
            .map(|k| parts[..k].join("/"))
            .find(|m| found.contains_key(m))
    };
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (module, code) in &found {
        let parent: Vec<String> = module.rsplit_once('/').map_or(Vec::new(), |(p, _)| {
            p.split('/').map(String::from).collect()
        });
        let is_dir = found.keys().any(|k| k.starts_with(&format!("{module}/")));
        let deps = graph.entry(module.clone()).or_default();
        for line in code.lines().map(str::trim).filter(|l| !l.starts_with("//")) {
            for (i, _) in line.match_indices("crate::") {
                if let Some(m) = deepest(&segments(&line[i + 7..])) {
                    deps.insert(m);
                }
            }
            for (i, _) in line.match_indices("super::") {
                let before = line[..i].chars().next_back();
                if before.is_some_and(|c| c.is_alphanumeric() || c == ':' || c == '_') {
                    continue;
                }
                let mut parts = parent.clone();
                parts.extend(segments(&line[i + 7..]));
                if let Some(m) = deepest(&parts) {
                    deps.insert(m);
                }
            }
            if is_dir {
                for (i, _) in line.match_indices("::") {
                    let head: String = line[..i]
                        .chars()
                        .rev()
                        .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                        .collect::<String>()
                        .chars()
                        .rev()
                        .collect();
                    let child = format!("{module}/{head}");
                    let qualified = line[..i - head.len()].ends_with("::");
                    if !head.is_empty() && !qualified && found.contains_key(&child) {
                        deps.insert(child);
                    }
                }
            }
        }
        deps.remove(module);
    }
    graph
}

/// A cycle through `graph`, if there is one.
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut c = path[i..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for d in graph.get(n).into_iter().flatten() {
            if let Some(c) = visit(d, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|n| visit(n, graph, &mut Vec::new(), &mut done))
}

#[test]
fn modules_depend_on_each_other_one_way() {
    let graph = dependencies();
    assert!(graph.len() > 40, "modules found: {:?}", graph.keys());
    assert!(graph["compress"].contains("codec"));
    // Down to the modules inside modules.
    assert!(graph["codec/directory"].contains("codec/corrections"));
    assert!(graph["lattice/search"].contains("lattice/job"));
    assert!(graph["codec"].contains("codec/container"));
    assert_eq!(cycle(&graph), None, "{graph:#?}");
}

#[test]
fn the_cycle_check_finds_a_cycle() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (a, b) in [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")] {
        g.entry(a.into()).or_default().insert(b.into());
    }
    assert_eq!(
        cycle(&g),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
    g.get_mut("c").unwrap().remove("a");
    assert_eq!(cycle(&g), None);
}
