//! The `architecture` rule: what ARCHITECTURE.md (and the README, the
//! benchmarks and `docs/`) say about where things live is true. Every path it names in code spans (`server/src/http/`,
//! `store/batches.rs`, `lib.rs`) exists, relative to the repository's root or
//! to a crate's folder or its `src/`; and its crate table names every member
//! of the workspace, and no folder that is not one.

use std::collections::BTreeSet;

use pulldown_cmark::{Event, Parser};

use super::{Tree, Violation, markdown_options, violation};

const ARCHITECTURE_RULE: &str = "architecture";

/// The map this rule holds to the tree.
pub const ARCHITECTURE: &str = "ARCHITECTURE.md";

/// The endings of a code span that names a file.
const FILE_ENDINGS: &[&str] = &[
    ".rs", ".md", ".toml", ".sql", ".mjs", ".js", ".css", ".html", ".json",
];

/// What the map names that the build or a run makes, not the repository.
const MADE_BY_RUNS: &[(&str, &str)] = &[
    (
        "static/pkg/",
        "the WASM build (`cargo xtask build-wasm`) writes it",
    ),
    (
        "static/pkg-viewer/",
        "the WASM build (`cargo xtask build-wasm`) writes the viewer's build there",
    ),
    ("data/study.db", "`cargo xtask run` creates the study database"),
    (
        "data/postgres/",
        "`cargo xtask run --postgres` creates its local PostgreSQL cluster",
    ),
    ("target/", "build and test output"),
];

/// Names that look like paths and are not: (name, what it is).
const NOT_PATHS: &[(&str, &str)] = &[(
    "raffle/export.csv",
    "the codebook's name for the raffle export, the tail of its route",
)];

/// Media types look like paths.
const MEDIA_TYPES: &[&str] = &["application/", "text/", "image/", "multipart/"];

/// A code span that names a file or folder of the repository: no spaces, no
/// URL path (`/admin`), no placeholder or media type, and a `/` or a file's ending.
fn named_path(span: &str) -> Option<&str> {
    if MEDIA_TYPES
        .iter()
        .chain(MADE_BY_RUNS.iter().map(|(p, _)| p))
        .any(|p| span.starts_with(p))
        || NOT_PATHS.iter().any(|(name, _)| span == *name)
    {
        return None;
    }
    let plain = span
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b"._/-".contains(&b));
    let looks = span.contains('/') || FILE_ENDINGS.iter().any(|e| span.ends_with(e));
    (plain && looks && !span.starts_with('/') && !span.starts_with("http") && !span.contains(".."))
        .then_some(span)
}

/// Whether `path` exists relative to the root, a crate's folder or its `src/`;
/// a bare file name, anywhere.
fn exists(path: &str, tree: &Tree, crates: &[String]) -> bool {
    let folder = path.trim_end_matches('/');
    let known = |p: &str| tree.files.contains(p) || tree.dirs.contains(p);
    if !path.contains('/') {
        return tree
            .files
            .iter()
            .any(|f| f == path || f.ends_with(&format!("/{path}")));
    }
    known(folder)
        || crates
            .iter()
            .any(|c| known(&format!("{c}/{folder}")) || known(&format!("{c}/src/{folder}")))
}

/// The workspace's members, from the root `Cargo.toml`'s `members = [...]`.
pub fn workspace_members(cargo_toml: &str) -> Vec<String> {
    let Some(start) = cargo_toml.find("members") else {
        return Vec::new();
    };
    let list = &cargo_toml[start..];
    let (Some(open), Some(close)) = (list.find('['), list.find(']')) else {
        return Vec::new();
    };
    list[open + 1..close]
        .split(',')
        .map(|m| m.trim().trim_matches('"').to_owned())
        .filter(|m| !m.is_empty())
        .collect()
}

/// The documents whose code spans name paths that must exist: the map,
/// the README, the benchmarks and everything in `docs/`.
pub fn names_paths(path: &str) -> bool {
    ["ARCHITECTURE.md", "README.md", "BENCHMARKS.md"].contains(&path)
        || path.starts_with("docs/") && path.ends_with(".md")
}

/// Every path a document names in its code spans exists.
pub fn named_paths(md_path: &str, contents: &str, tree: &Tree, members: &[String]) -> Vec<Violation> {
    let line_at = |offset: usize| contents[..offset].matches('\n').count() + 1;
    Parser::new_ext(contents, markdown_options())
        .into_offset_iter()
        .filter_map(|(event, range)| match event {
            Event::Code(span) => named_path(&span)
                .filter(|path| !exists(path, tree, members))
                .map(|path| {
                    violation(
                        md_path,
                        line_at(range.start),
                        ARCHITECTURE_RULE,
                        format!("`{path}` is named but is not in the repository"),
                    )
                }),
            _ => None,
        })
        .collect()
}

/// The rule on ARCHITECTURE.md's text, against the tree and the members.
pub fn architecture(contents: &str, tree: &Tree, members: &[String]) -> Vec<Violation> {
    let mut violations = named_paths(ARCHITECTURE, contents, tree, members);
    let line_at = |offset: usize| contents[..offset].matches('\n').count() + 1;
    let mut table_crates = BTreeSet::new();
    for (event, range) in Parser::new_ext(contents, markdown_options()).into_offset_iter() {
        let Event::Code(span) = event else { continue };
        // A row of the crate table starts with the crate's folder in a code span.
        let line_start = contents[..range.start].rfind('\n').map_or(0, |i| i + 1);
        if contents[line_start..range.start] == *"| " {
            table_crates.insert((span.to_string(), line_at(range.start)));
        }
    }
    let listed: BTreeSet<&str> = table_crates.iter().map(|(c, _)| c.as_str()).collect();
    for member in members {
        if !listed.contains(member.as_str()) {
            violations.push(violation(
                ARCHITECTURE,
                1,
                ARCHITECTURE_RULE,
                format!("the crate table does not name the workspace member `{member}`"),
            ));
        }
    }
    for (name, line) in &table_crates {
        if !members.iter().any(|m| m == name) {
            violations.push(violation(
                ARCHITECTURE,
                *line,
                ARCHITECTURE_RULE,
                format!("the crate table names `{name}`, which is not a workspace member"),
            ));
        }
    }
    violations
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree() -> Tree {
        Tree::new(
            [
                "server/src/http/mod.rs",
                "server/src/store/batches.rs",
                "shared/src/lib.rs",
                "README.md",
            ],
            [],
        )
    }

    fn members() -> Vec<String> {
        vec!["shared".into(), "server".into()]
    }

    const TABLE: &str = "| crate | what |\n|---|---|\n| `shared` | core |\n| `server` | server |\n\n";

    fn found(text: &str) -> Vec<String> {
        architecture(text, &tree(), &members())
            .iter()
            .map(|v| v.to_string())
            .collect()
    }

    #[test]
    fn a_path_that_is_not_there_is_reported() {
        let text = format!("{TABLE}The routes are in `server/src/routes/` and `log.rs`.\n");
        assert_eq!(
            found(&text),
            [
                "ARCHITECTURE.md:6: architecture: `server/src/routes/` is named but is not in the repository",
                "ARCHITECTURE.md:6: architecture: `log.rs` is named but is not in the repository",
            ]
        );
    }

    #[test]
    fn paths_from_the_root_a_crate_or_its_src_and_non_paths_are_not_reported() {
        let text = format!(
            "{TABLE}`server/src/http/`, `http/mod.rs`, `store/batches.rs`, `lib.rs`, `README.md`, \
             `/admin/export/{{name}}`, `http::router`, `a b/c`, `application/json`, `static/pkg/`, \
             `raffle/export.csv`.\n"
        );
        assert_eq!(found(&text), Vec::<String>::new());
    }

    #[test]
    fn the_crate_table_names_exactly_the_members() {
        let text = "| crate | what |\n|---|---|\n| `shared` | core |\n| `loadtest` | a tool |\n";
        assert_eq!(
            found(text),
            [
                "ARCHITECTURE.md:1: architecture: the crate table does not name the workspace member `server`",
                "ARCHITECTURE.md:4: architecture: the crate table names `loadtest`, which is not a workspace member",
            ]
        );
    }

    #[test]
    fn members_are_read_from_the_root_manifest() {
        let toml = "[workspace]\nresolver = \"3\"\nmembers = [\"shared\", \"server\",\n \"xtask\"]\nexclude = [\"fuzz\"]\n";
        assert_eq!(workspace_members(toml), ["shared", "server", "xtask"]);
    }
}
