//! The crate's modules use each other as a tree, never in a cycle (ARCHITECTURE.md: shared
//! small types live in a leaf module that both sides import). The graph is read from the
//! sources: every `crate::<module>` path outside comments and `#[cfg(test)]` code.

use std::collections::BTreeMap;
use std::path::Path;

fn module_graph() -> BTreeMap<String, Vec<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files: Vec<(String, String)> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .filter(|p| p.file_stem().is_some_and(|s| s != "lib"))
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    files.sort();
    let names: Vec<String> = files.iter().map(|(n, _)| n.clone()).collect();
    let mut graph = BTreeMap::new();
    for (name, text) in &files {
        let code = text.split("#[cfg(test)]").next().unwrap();
        let mut deps = Vec::new();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for (i, _) in line.match_indices("crate::") {
                let rest = &line[i + "crate::".len()..];
                let mut used: Vec<&str> = Vec::new();
                if let Some(group) = rest.strip_prefix('{') {
                    let group = group.split('}').next().unwrap_or("");
                    used.extend(
                        group
                            .split(',')
                            .map(|s| s.trim().split("::").next().unwrap()),
                    );
                } else {
                    let end = rest
                        .find(|c: char| !(c.is_ascii_lowercase() || c == '_'))
                        .unwrap_or(rest.len());
                    used.push(&rest[..end]);
                }
                for u in used {
                    if u != name && names.iter().any(|n| n == u) && !deps.iter().any(|d| d == u) {
                        deps.push(u.to_string());
                    }
                }
            }
        }
        deps.sort();
        graph.insert(name.clone(), deps);
    }
    graph
}

/// A path `a -> ... -> a` in the graph, if any.
fn find_cycle(graph: &BTreeMap<String, Vec<String>>) -> Option<Vec<String>> {
    fn visit(
        graph: &BTreeMap<String, Vec<String>>,
        node: &str,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_string(), 1);
        path.push(node.to_string());
        for next in &graph[node] {
            match state.get(next.as_str()).copied().unwrap_or(0) {
                1 => {
                    let start = path.iter().position(|p| p == next).unwrap();
                    let mut cycle = path[start..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(graph, next, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(node.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if state.get(node.as_str()).copied().unwrap_or(0) == 0
            && let Some(c) = visit(graph, node, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn modules_form_no_cycle() {
    let graph = module_graph();
    // The reader sees the uses: a graph without edges would pass for the wrong reason.
    assert!(graph["discretize"].contains(&"ss".to_string()), "{graph:?}");
    assert!(
        graph["error"].contains(&"timebase".to_string()),
        "{graph:?}"
    );
    assert_eq!(find_cycle(&graph), None, "{graph:#?}");
}

#[test]
fn the_cycle_finder_finds_cycles() {
    let mut g: BTreeMap<String, Vec<String>> = BTreeMap::new();
    g.insert("a".into(), vec!["b".into()]);
    g.insert("b".into(), vec!["c".into()]);
    g.insert("c".into(), vec!["a".into()]);
    assert_eq!(
        find_cycle(&g),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
}
