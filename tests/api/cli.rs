//! `sophie serve` as the browser tests start it: two lines on stdout, read
//! by `api_client::served` as every other starter reads them.

use api_client::served::Served;

#[test]
fn serve_prints_the_listening_line_and_the_admin_line() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("nested").join("study.db");
    let served = Served::command(env!("CARGO_BIN_EXE_sophie"), &db)
        .arg("--static-dir")
        .arg(dir.path())
        .env_remove("SOPHIE_ADMIN_TOKEN")
        .start()
        .expect("the binary starts");
    let addr = served.addr();
    assert_eq!(addr.ip().to_string(), "127.0.0.1");
    assert_ne!(addr.port(), 0, "the real bound port is printed");
    assert_eq!(served.url(), format!("http://{addr}"));
    let token = served
        .generated_admin_token()
        .expect("a generated token")
        .to_owned();
    assert!(token.len() >= 32, "a generated token: {token}");
    let stopped = served.stop().unwrap();
    assert!(
        stopped.status.success(),
        "SIGTERM is a clean stop: {}",
        stopped.status
    );
    let mut lines = stopped.stdout.lines();
    assert_eq!(lines.next(), Some(format!("listening on http://{addr}").as_str()));
    let admin = lines.next().unwrap();
    let rest = admin
        .strip_prefix(&format!("admin: http://{addr}/admin  token: {token} "))
        .expect(admin);
    assert!(rest.starts_with("(generated and stored in "), "{rest}");
    assert_eq!(lines.next(), None, "nothing else on stdout");
    assert!(db.exists(), "the database and its folder are created");
}
