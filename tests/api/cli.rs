//! `sophie serve` as the browser tests start it: two lines on stdout.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[test]
fn serve_prints_the_listening_line_and_the_admin_line() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("nested").join("study.db");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db"])
        .arg(&db)
        .arg("--static-dir")
        .arg(dir.path())
        .env_remove("SOPHIE_ADMIN_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the binary starts");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let listening = lines.next().unwrap().unwrap();
    let admin = lines.next().unwrap().unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    let addr = listening.strip_prefix("listening on http://").expect(&listening);
    let port: u16 = addr.strip_prefix("127.0.0.1:").unwrap().parse().unwrap();
    assert_ne!(port, 0, "the real bound port is printed");
    let rest = admin
        .strip_prefix(&format!("admin: http://{addr}/admin  token: "))
        .expect(&admin);
    assert!(rest.len() >= 32, "a generated token: {rest}");
    assert!(db.exists(), "the database and its folder are created");
}
