//! The `server-layers` rule: the server's modules form layers that import
//! only downwards ([`SERVER_LAYERS`]), and no module imports a module that
//! imports it back.
//!
//! A module is a file of `server/src/` (`x/mod.rs` is `x`). It imports what
//! its code (comments and strings left out) names through `crate::…`,
//! `super::…`, `self::…` or, for the modules it declares, `child::…`. A path
//! is taken to the deepest module it names. A folder's `mod.rs` that
//! re-exports from its children is a facade, not a dependency: a child that
//! names its parent depends on it only for an item the parent itself defines.

use std::collections::{BTreeMap, BTreeSet};

use super::{Violation, is_ident_byte, lex, line_of, violation};

const SERVER_LAYERS_RULE: &str = "server-layers";

/// The server's layers, lowest first. A module may name modules of its own
/// layer (if no cycle results) and of the layers below, never above.
pub const SERVER_LAYERS: &[&[&str]] = &[
    &[
        "assign",
        "clock",
        "config",
        "domain",
        "locale",
        "recruitment",
        "text",
    ],
    &["store"],
    &["ingest"],
    &["service"],
    &["http"],
    &["startup"],
    &["cli"],
];

/// The crate roots, which declare the layers and name them all.
const CRATE_ROOTS: &[&str] = &["server/src/lib.rs", "server/src/main.rs"];

const SERVER_SRC: &str = "server/src/";

/// `server/src/http/mod.rs` → `["http"]`; `server/src/http/api.rs` → `["http", "api"]`.
fn module_of(path: &str) -> Option<Vec<String>> {
    let inner = path.strip_prefix(SERVER_SRC)?.strip_suffix(".rs")?;
    if CRATE_ROOTS.contains(&path) {
        return None;
    }
    let mut segments: Vec<String> = inner.split('/').map(str::to_owned).collect();
    if segments.last().is_some_and(|s| s == "mod") {
        segments.pop();
    }
    Some(segments)
}

/// The identifier that starts at `at` in `code`, if any.
fn ident_at(code: &[u8], at: usize) -> Option<(String, usize)> {
    let end = (at..code.len())
        .find(|&i| !is_ident_byte(code[i]))
        .unwrap_or(code.len());
    (end > at && !code[at].is_ascii_digit())
        .then(|| (String::from_utf8_lossy(&code[at..end]).into_owned(), end))
}

/// The paths `code` names after `start` (e.g. `crate`): `a::b::c`, and for
/// `start::{a::b, c}` each first-level branch. Each with its byte offset.
fn paths_after(code: &str, start: &str) -> Vec<(usize, Vec<String>)> {
    let bytes = code.as_bytes();
    let pattern = format!("{start}::");
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(found) = code[from..].find(&pattern) {
        let at = from + found;
        from = at + pattern.len();
        if at > 0 && is_ident_byte(bytes[at - 1]) || at > 1 && &code[at - 2..at] == "::" {
            continue;
        }
        let mut branches = Vec::new();
        if bytes.get(from) == Some(&b'{') {
            // Each branch of a group: the segments up to `,`, `{` or `}`.
            let mut depth = 0;
            let mut i = from;
            let mut branch_start = true;
            while i < bytes.len() {
                match bytes[i] {
                    b'{' => {
                        depth += 1;
                        branch_start = depth == 1;
                    }
                    b'}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    b',' if depth == 1 => branch_start = true,
                    b if branch_start && is_ident_byte(b) => {
                        branches.push(i);
                        branch_start = false;
                    }
                    _ => {}
                }
                i += 1;
            }
        } else {
            branches.push(from);
        }
        for branch in branches {
            let mut segments = Vec::new();
            let mut i = branch;
            while let Some((ident, end)) = ident_at(bytes, i) {
                segments.push(ident);
                if code[end..].starts_with("::") {
                    i = end + 2;
                } else {
                    break;
                }
            }
            if !segments.is_empty() {
                out.push((at, segments));
            }
        }
    }
    out
}

/// Whether `code` defines an item called `name` (not a re-export).
fn defines(code: &str, name: &str) -> bool {
    [
        "fn",
        "struct",
        "enum",
        "const",
        "static",
        "trait",
        "type",
        "macro_rules!",
    ]
    .iter()
    .any(|kind| {
        code.match_indices(&format!("{kind} {name}")).any(|(i, m)| {
            let after = code.as_bytes().get(i + m.len());
            let before = i.checked_sub(1).map(|b| code.as_bytes()[b]);
            !after.is_some_and(|&b| is_ident_byte(b)) && !before.is_some_and(is_ident_byte)
        })
    })
}

/// One file of the server: its module and its code without comments and strings.
struct ModuleFile<'a> {
    path: &'a str,
    src: &'a str,
    module: Vec<String>,
    code: String,
}

/// Every import of a module by another, found in `files`, with where it is.
fn imports<'a>(modules: &[ModuleFile<'a>]) -> Vec<(&'a str, usize, Vec<String>, Vec<String>)> {
    let known: BTreeMap<&[String], &ModuleFile> = modules.iter().map(|m| (m.module.as_slice(), m)).collect();
    let mut out = Vec::new();
    for m in modules {
        let declared: BTreeSet<String> = m
            .code
            .match_indices("mod ")
            .filter(|(i, _)| *i == 0 || !is_ident_byte(m.code.as_bytes()[i - 1]))
            .filter_map(|(i, _)| ident_at(m.code.as_bytes(), i + 4).map(|(name, _)| name))
            .collect();
        let mut named: Vec<(usize, Vec<String>)> = paths_after(&m.code, "crate");
        let parent = &m.module[..m.module.len() - 1];
        for (at, rest) in paths_after(&m.code, "super") {
            named.push((at, parent.iter().cloned().chain(rest).collect()));
        }
        for (at, rest) in paths_after(&m.code, "self") {
            named.push((at, m.module.iter().cloned().chain(rest).collect()));
        }
        for child in &declared {
            for (at, rest) in paths_after(&m.code, child) {
                let mut path = m.module.clone();
                path.push(child.clone());
                path.extend(rest);
                named.push((at, path));
            }
        }
        for (at, path) in named {
            let Some(depth) = (1..=path.len()).rev().find(|&d| known.contains_key(&path[..d])) else {
                continue;
            };
            let target = &path[..depth];
            if target == m.module.as_slice() {
                continue;
            }
            // A parent named by its child: only for what the parent defines.
            if m.module.starts_with(target) {
                let item = path.get(depth);
                if !item.is_some_and(|item| defines(&known[target].code, item)) {
                    continue;
                }
            }
            out.push((m.path, line_of(m.src, at), m.module.clone(), target.to_vec()));
        }
    }
    out
}

fn layer_of(module: &[String]) -> Option<usize> {
    SERVER_LAYERS
        .iter()
        .position(|layer| layer.contains(&module[0].as_str()))
}

/// The rule on every file of the server (`files` may hold others).
pub fn server_layers(files: &[(String, String)]) -> Vec<Violation> {
    let modules: Vec<ModuleFile> = files
        .iter()
        .filter_map(|(path, src)| {
            Some(ModuleFile {
                module: module_of(path)?,
                path,
                src,
                code: lex(src).code,
            })
        })
        .collect();
    let mut violations = Vec::new();
    for m in &modules {
        if layer_of(&m.module).is_none() {
            violations.push(violation(
                m.path,
                1,
                SERVER_LAYERS_RULE,
                format!("`{}` is in no layer: add it to SERVER_LAYERS", m.module[0]),
            ));
        }
    }
    let edges = imports(&modules);
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (path, line, from, to) in &edges {
        if let (Some(a), Some(b)) = (layer_of(from), layer_of(to))
            && a < b
        {
            violations.push(violation(
                path,
                *line,
                SERVER_LAYERS_RULE,
                format!(
                    "`{}` (layer {a}) imports `{}` (layer {b}), a layer above it",
                    from.join("::"),
                    to.join("::")
                ),
            ));
        }
        graph.entry(from.clone()).or_default().insert(to.clone());
    }
    for cycle in cycles(&graph) {
        let first = &cycle[0];
        let file = modules
            .iter()
            .find(|m| &m.module == first)
            .map_or("server/src", |m| m.path);
        let names: Vec<String> = cycle.iter().chain([first]).map(|m| m.join("::")).collect();
        violations.push(violation(
            file,
            1,
            SERVER_LAYERS_RULE,
            format!("a module cycle: {}", names.join(" -> ")),
        ));
    }
    violations
}

/// The cycles of `graph`, one per strongly connected component of more than
/// one module (Tarjan's algorithm), each as a path around it.
fn cycles(graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct Tarjan<'g> {
        graph: &'g BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<&'g Vec<String>, usize>,
        low: BTreeMap<&'g Vec<String>, usize>,
        stack: Vec<&'g Vec<String>>,
        on_stack: BTreeSet<&'g Vec<String>>,
        components: Vec<Vec<&'g Vec<String>>>,
    }
    impl<'g> Tarjan<'g> {
        fn visit(&mut self, v: &'g Vec<String>) {
            let i = self.index.len();
            self.index.insert(v, i);
            self.low.insert(v, i);
            self.stack.push(v);
            self.on_stack.insert(v);
            for w in self.graph.get(v).into_iter().flatten() {
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let low = self.low[v].min(self.low[w]);
                    self.low.insert(v, low);
                } else if self.on_stack.contains(w) {
                    let low = self.low[v].min(self.index[w]);
                    self.low.insert(v, low);
                }
            }
            if self.low[v] == self.index[v] {
                let mut component = Vec::new();
                while let Some(w) = self.stack.pop() {
                    self.on_stack.remove(w);
                    component.push(w);
                    if w == v {
                        break;
                    }
                }
                if component.len() > 1 {
                    self.components.push(component);
                }
            }
        }
    }
    let mut tarjan = Tarjan {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        components: Vec::new(),
    };
    for v in graph.keys() {
        if !tarjan.index.contains_key(v) {
            tarjan.visit(v);
        }
    }
    // A path around each component: from its smallest module, always on to
    // a module of the component not yet on the path (or back to the start).
    tarjan
        .components
        .into_iter()
        .map(|component| {
            let members: BTreeSet<&Vec<String>> = component.iter().copied().collect();
            let start = *members.iter().next().expect("a component has members");
            let mut path = vec![start.clone()];
            let mut at = start;
            while let Some(next) = graph[at]
                .iter()
                .find(|w| members.contains(w) && !path.contains(w))
            {
                path.push(next.clone());
                at = next;
            }
            path
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The violations in a tree of files, each given as `path | code`.
    fn found(files: &[&str]) -> Vec<String> {
        let files: Vec<(String, String)> = files
            .iter()
            .map(|f| {
                let (path, code) = f.split_once(" | ").expect("`path | code`");
                (path.to_owned(), code.to_owned())
            })
            .collect();
        server_layers(&files).iter().map(|v| v.to_string()).collect()
    }

    fn assert_cycle(files: &[&str], cycle: &str) {
        let v = found(files);
        assert!(
            v.iter().any(|v| v.contains(&format!("a module cycle: {cycle}"))),
            "{cycle}: {v:?}"
        );
    }

    #[test]
    fn a_module_cycle_is_reported() {
        // The cycle of the issue: startup defines the state the routes use,
        // and calls the routes' router.
        assert_cycle(
            &[
                "server/src/startup.rs | //! s\nuse crate::http::router;\npub struct AppState;\n",
                "server/src/http/mod.rs | //! h\nuse crate::startup::AppState;\npub fn router() {}\n",
            ],
            "http -> startup -> http",
        );
        // Two siblings.
        assert_cycle(
            &[
                "server/src/http/mod.rs | //! h\npub mod auth;\npub mod json;\n",
                "server/src/http/auth.rs | //! a\nuse crate::http::json::accepts_html;\n",
                "server/src/http/json.rs | //! j\nuse super::auth::Admin;\n",
            ],
            "http::auth -> http::json -> http::auth",
        );
    }

    #[test]
    fn a_parent_and_its_child_naming_each_other_is_a_cycle_when_the_parent_defines_the_item() {
        assert_cycle(
            &[
                "server/src/http/mod.rs | //! h\nmod auth;\npub fn accepts_html() {}\nfn r() { auth::gate(); }\n",
                "server/src/http/auth.rs | //! a\nfn gate() { crate::http::accepts_html(); }\n",
            ],
            "http -> http::auth -> http",
        );
        // A re-export in the parent is a facade: no cycle.
        let v = found(&[
            "server/src/http/mod.rs | //! h\nmod auth;\nmod state;\npub use state::AppState;\nfn r() { auth::gate(); }\n",
            "server/src/http/state.rs | //! s\npub struct AppState;\n",
            "server/src/http/auth.rs | //! a\nuse crate::http::AppState;\nfn gate() {}\n",
        ]);
        assert_eq!(v, Vec::<String>::new());
    }

    #[test]
    fn an_import_upwards_is_reported_where_it_is() {
        let v = found(&[
            "server/src/store/mod.rs | //! s\n\nuse crate::service::Services;\n",
            "server/src/service/mod.rs | //! s\npub struct Services;\n",
        ]);
        assert_eq!(
            v,
            [
                "server/src/store/mod.rs:3: server-layers: `store` (layer 1) imports `service` (layer 3), a layer above it"
            ]
        );
    }

    #[test]
    fn a_module_in_no_layer_is_reported() {
        let v = found(&["server/src/misc.rs | //! m\n"]);
        assert_eq!(
            v,
            ["server/src/misc.rs:1: server-layers: `misc` is in no layer: add it to SERVER_LAYERS"]
        );
    }

    #[test]
    fn imports_downwards_grouped_or_in_comments_are_not_reported() {
        let v = found(&[
            "server/src/http/mod.rs | //! h\n// crate::cli::run is named in a comment only\nuse crate::{service::Services, store::{Store}};\nconst S: &str = \"crate::cli\";\n",
            "server/src/service/mod.rs | //! s\nuse crate::store::Store;\npub struct Services;\n",
            "server/src/store/mod.rs | //! s\npub struct Store;\n",
            "server/src/cli/mod.rs | //! c\nuse crate::http;\n",
            "server/src/lib.rs | //! l\npub mod cli;\npub mod http;\n",
        ]);
        assert_eq!(v, Vec::<String>::new());
    }

    #[test]
    fn grouped_paths_are_read_branch_by_branch() {
        let got = paths_after("use crate::{a::b, c, d::{e, f}};", "crate");
        let segments: Vec<Vec<String>> = got.into_iter().map(|(_, s)| s).collect();
        assert_eq!(segments, [vec!["a", "b"], vec!["c"], vec!["d"]]);
    }
}
