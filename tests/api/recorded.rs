//! `sophie simulate` and `sophie power` print, byte for byte, what they
//! printed before their statistics moved into the `study` crate
//! (`recorded/`, made by the same commands then): tables, JSON and the
//! power curve's figure, for fixed seeds. Re-record on purpose with
//! `SOPHIE_RECORD=1 cargo test -p sophie-server --test api recorded`.

use std::path::{Path, PathBuf};

use crate::tools::sophie;

/// The power of table 3.1's states, small enough for a test.
const POWER_STATES: &[&str] = &[
    "power",
    "--comparison",
    "3.1.states",
    "--n",
    "5:15:5",
    "--studies",
    "20",
    "--seed",
    "3",
];

/// Each recorded output: its file and the arguments that print it. The
/// tests run in `server/`, so the teacher file is named from there.
const COMMANDS: &[(&str, &[&str])] = &[
    (
        "simulate-noisy.txt",
        &[
            "simulate",
            "--teacher",
            "noisy",
            "--sessions",
            "10",
            "--seed",
            "4",
        ],
    ),
    (
        "simulate-people.json",
        &[
            "simulate",
            "--teacher",
            "../teachers/people.toml",
            "--sessions",
            "6",
            "--seed",
            "2",
            "--format",
            "json",
        ],
    ),
    (
        "simulate-source.txt",
        &["simulate", "--compare-source", "--sessions", "8", "--seed", "3"],
    ),
    ("power-states.txt", POWER_STATES),
    (
        "power-undo.json",
        &[
            "power",
            "--a",
            "baseline",
            "--b",
            "undo",
            "--measure",
            "failures",
            "--n",
            "5:10:5",
            "--studies",
            "12",
            "--format",
            "json",
        ],
    ),
];

fn recorded() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/api/recorded")
}

/// `printed` is the recorded `name`, byte for byte (with `SOPHIE_RECORD`
/// set: `printed` becomes the record).
fn as_recorded(name: &str, printed: &str, what: &str) {
    let path = recorded().join(name);
    if std::env::var_os("SOPHIE_RECORD").is_some() {
        std::fs::write(&path, printed).unwrap();
        return;
    }
    let kept = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(printed == kept, "{what} differs from {}", path.display());
}

#[test]
fn simulate_and_power_print_as_recorded() {
    for (name, args) in COMMANDS {
        as_recorded(name, &sophie(args), &format!("sophie {args:?}"));
    }
}

#[test]
fn the_power_curve_draws_as_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("power.svg");
    let svg_arg = svg.to_str().unwrap();
    sophie(&[POWER_STATES, &["--svg", svg_arg]].concat());
    as_recorded(
        "power-states.svg",
        &std::fs::read_to_string(&svg).unwrap(),
        "the figure",
    );
}
