//! Inside each crate, modules depend on each other one way: no two modules (directly or
//! through others) use each other. Read from the sources (`crate::name` paths).

#![allow(clippy::unwrap_used)] // test helpers: a failed unwrap is a failed test

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module name -> the crate modules its file refers to.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut names = BTreeSet::new();
    let mut texts = BTreeMap::new();
    for entry in std::fs::read_dir(src).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "rs") {
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            if name != "lib" && name != "main" {
                names.insert(name.clone());
                texts.insert(name, std::fs::read_to_string(&path).unwrap());
            }
        }
    }
    let mut graph = BTreeMap::new();
    for (name, text) in &texts {
        let mut uses = BTreeSet::new();
        for (i, _) in text.match_indices("crate::") {
            let rest = &text[i + "crate::".len()..];
            let word: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            if names.contains(&word) && &word != name {
                uses.insert(word);
            }
            // `use crate::{a, b}` groups.
            if rest.starts_with('{') {
                let group: String = rest.chars().skip(1).take_while(|c| *c != '}').collect();
                for part in group.split(',') {
                    let word: String =
                        part.trim().chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                    if names.contains(&word) && &word != name {
                        uses.insert(word);
                    }
                }
            }
        }
        graph.insert(name.clone(), uses);
    }
    graph
}

/// A cycle, if there is one (depth-first search).
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(pos) = stack.iter().position(|n| n == node) {
            let mut cycle = stack[pos..].to_vec();
            cycle.push(node.to_string());
            return Some(cycle);
        }
        if done.contains(node) {
            return None;
        }
        stack.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(c) = visit(next, graph, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for node in graph.keys() {
        if let Some(c) = visit(node, graph, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn modules_inside_each_crate_depend_one_way() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    for src in [
        "crates/reconf-bistable/src",
        "crates/reconf-origami/src",
        "crates/reconf-control/src",
        "crates/reconf-protocol/src",
        "crates/reconf-hw/src",
        "crates/reconf-cli/src",
        "pybridge/src",
    ] {
        let graph = module_graph(&root.join(src));
        assert!(graph.len() > 1, "{src}: no modules found");
        if let Some(cycle) = find_cycle(&graph) {
            panic!("{src}: modules use each other: {}", cycle.join(" -> "));
        }
    }
}
