//! `served` against stand-ins for `sophie serve`: shell scripts that print
//! what the server prints (or not), so that starting, reading the two
//! lines, capturing, signalling and the errors are checked without a build
//! of the server (the API tests start the real binary with it).

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::time::{Duration, Instant};

use api_client::served::{Output, ServeCommand, Served, ServedError, Signal, target_binary};

/// `sophie` stood in for by `/bin/sh` reading the script `serve` in `dir`
/// (its working directory): `sh serve --addr ... --db ...` runs it with the
/// arguments after `serve` as `$@`. A script made executable and run at once
/// could meet ETXTBSY, while another test's fork still holds it open for writing.
fn script(dir: &Path, body: &str) -> ServeCommand {
    std::fs::write(dir.join("serve"), format!("{body}\n")).unwrap();
    Served::command("/bin/sh", dir.join("study.db")).current_dir(dir)
}

/// Prints the two lines as `sophie serve` does, its arguments to
/// `$ARGS_FILE`, a log line to stderr; exits 0 on SIGTERM, after saying so.
const SERVER: &str = r#"
trap 'echo "shutting down" >&2; echo "bye"; exit 0' TERM
echo "$@" > "$ARGS_FILE"
echo "listening on http://127.0.0.1:45678"
echo "admin: http://127.0.0.1:45678/admin  token: 0123abcd (generated and stored in x.db; shown once)"
echo "starting up, SOPHIE_REHEARSAL=$SOPHIE_REHEARSAL" >&2
while true; do sleep 0.02; done
"#;

fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

#[test]
fn the_lines_are_read_the_arguments_passed_and_sigterm_stops_it() {
    let dir = tempfile::tempdir().unwrap();
    let args_file = dir.path().join("args");
    let served = script(dir.path(), SERVER)
        .arg("--rehearsal")
        .env("ARGS_FILE", &args_file)
        .env("SOPHIE_REHEARSAL", "true")
        .stderr(Output::Capture)
        .start()
        .unwrap();
    assert_eq!(served.url(), "http://127.0.0.1:45678");
    assert_eq!(served.port(), 45678);
    assert!(
        served
            .admin_line()
            .unwrap()
            .starts_with("admin: http://127.0.0.1:45678/admin")
    );
    assert_eq!(served.generated_admin_token(), Some("0123abcd"));
    let line = served
        .wait_for_stderr(|l| l.starts_with("starting up"), Duration::from_secs(10))
        .expect("the log line");
    assert_eq!(line, "starting up, SOPHIE_REHEARSAL=true");
    let args = std::fs::read_to_string(&args_file).unwrap();
    assert_eq!(
        args.trim(),
        format!(
            "--addr 127.0.0.1:0 --db {} --rehearsal",
            dir.path().join("study.db").display()
        )
    );

    let stopped = served.stop().unwrap();
    assert!(stopped.status.success(), "{:?}", stopped.status);
    assert!(
        stopped
            .stdout
            .starts_with("listening on http://127.0.0.1:45678\nadmin: ")
    );
    assert!(stopped.stdout.ends_with("bye\n"), "{}", stopped.stdout);
    assert!(stopped.stderr.unwrap().contains("shutting down"));
}

#[test]
fn a_configured_token_is_not_a_generated_one_and_a_port_can_be_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let command = script(
        dir.path(),
        r#"echo "$@" > "$ARGS_FILE"
echo "listening on http://127.0.0.1:4321"
echo "admin: http://127.0.0.1:4321/admin  token: as configured (--admin-token, SOPHIE_ADMIN_TOKEN or the study file)"
exec sleep 30"#,
    );
    let args_file = dir.path().join("args");
    let served = command.port(4321).env("ARGS_FILE", &args_file).start().unwrap();
    assert_eq!(served.generated_admin_token(), None);
    assert!(served.admin_line().unwrap().contains("as configured"));
    assert!(std::fs::read_to_string(&args_file).unwrap().starts_with(&format!(
        "--addr 127.0.0.1:4321 --db {}",
        dir.path().join("study.db").display()
    )));
}

#[test]
fn sigkill_and_drop_end_the_process() {
    let dir = tempfile::tempdir().unwrap();
    let start = || {
        script(dir.path(), SERVER)
            .env("ARGS_FILE", dir.path().join("args"))
            .start()
            .unwrap()
    };
    let mut served = start();
    let status = served.kill().unwrap();
    assert_eq!(status.signal(), Some(9));
    assert!(
        served.signal(Signal::Term).is_err(),
        "no signal to a process gone"
    );

    let mut served = start();
    served.signal(Signal::Term).unwrap();
    assert!(served.wait().unwrap().success());

    let served = start();
    let pid = served.pid();
    assert!(alive(pid));
    drop(served);
    assert!(!alive(pid), "killed and reaped on drop");
}

#[test]
fn a_server_that_exits_first_says_why_with_its_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let error = script(dir.path(), "echo 'error: no study database' >&2\nexit 3")
        .stderr(Output::Capture)
        .start()
        .unwrap_err();
    let ServedError::Exited { status, stderr, .. } = &error else {
        panic!("{error}")
    };
    assert_eq!(status.code(), Some(3));
    assert_eq!(stderr.as_deref(), Some("error: no study database\n"));
    assert!(error.to_string().contains("error: no study database"), "{error}");
}

#[test]
fn another_first_line_or_none_in_time_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let error = script(dir.path(), "echo 'hello'\nexec sleep 30")
        .start()
        .unwrap_err();
    assert!(
        matches!(&error, ServedError::Unexpected { line, .. } if line == "hello"),
        "{error}"
    );

    let began = Instant::now();
    let error = script(dir.path(), "exec sleep 30")
        .startup_timeout(Duration::from_millis(300))
        .start()
        .unwrap_err();
    assert!(matches!(error, ServedError::Timeout { .. }), "{error}");
    assert!(began.elapsed() < Duration::from_secs(10));

    let error = Served::command(dir.path().join("missing"), "db")
        .start()
        .unwrap_err();
    assert!(matches!(error, ServedError::Spawn { .. }), "{error}");
}

#[test]
fn the_built_binary_is_in_the_target_folder_of_its_profile() {
    if std::env::var_os("CARGO_TARGET_DIR").is_none() {
        assert_eq!(
            target_binary(Path::new("/w"), "release"),
            Path::new("/w/target/release/sophie")
        );
    }
}
