//! Rebuilds the server when `static/` changes, since its files are embedded
//! in the binary (`src/http/static_files.rs`): a newly built game client in
//! `static/pkg/` must reach the next build. Warns when the client is missing.

use std::path::Path;

fn main() {
    // A folder here makes cargo watch every file beneath it, added ones too.
    println!("cargo:rerun-if-changed=../static");
    // The Fluent catalogues are embedded too (`src/locale`).
    println!("cargo:rerun-if-changed=locales");
    let wasm = Path::new("../static/pkg/sophie_client_bg.wasm");
    if !wasm.exists() {
        println!(
            "cargo:warning=static/pkg/sophie_client_bg.wasm is missing: this `sophie` has no game \
             (/play says so); build it with `cargo xtask build-wasm` or `cargo xtask run`, then build again"
        );
    }
}
