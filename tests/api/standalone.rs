//! The binary alone serves a study: `sophie` copied into an empty folder and
//! started there without `--static-dir` gives its pages, its static files
//! and the game client (when it was built) from what was embedded at build
//! time; `--static-dir` serves a named folder from disk instead.

use std::path::{Path, PathBuf};

use api_client::{ApiClient, PlayOptions, Player};
use reqwest::StatusCode;
use reqwest::header::{CONTENT_TYPE, ETAG, IF_NONE_MATCH};
use serde_json::Value;
use shared::api::{SessionStage, SurveySubmission};
use shared::simulate::{StopRule, Teacher};

use crate::helpers::{ADMIN_TOKEN, Served, answers, serve_command};

/// The repository's `static/` folder, which the binary embedded.
fn repository_static() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../static")
}

/// GET `path`: the status, the `Content-Type` and the body.
async fn get(url: &str, path: &str) -> (StatusCode, String, Vec<u8>) {
    let response = reqwest::get(format!("{url}{path}")).await.unwrap();
    let status = response.status();
    let content_type = response
        .headers()
        .get(CONTENT_TYPE)
        .map(|value| value.to_str().unwrap().to_owned())
        .unwrap_or_default();
    (status, content_type, response.bytes().await.unwrap().to_vec())
}

/// `sophie` copied alone into a fresh folder, serving from there (its working
/// directory) a new study whose database is in that folder too.
fn serve_alone(folder: &Path) -> Served {
    let exe = folder.join(format!("sophie{}", std::env::consts::EXE_SUFFIX));
    std::fs::copy(env!("CARGO_BIN_EXE_sophie"), &exe).expect("the binary is copied");
    Served::command(&exe, "study.db")
        .current_dir(folder)
        // Bots play faster than real time.
        .args(["--admin-token", ADMIN_TOKEN, "--rehearsal"])
        .env_remove("SOPHIE_STATIC_DIR")
        .env_remove("SOPHIE_STUDY")
        .start()
        .expect("the copied binary starts")
}

#[tokio::test]
async fn the_binary_copied_alone_into_an_empty_folder_serves_a_whole_study() {
    let folder = tempfile::tempdir().unwrap();
    let served = serve_alone(folder.path());
    let url = served.url().to_owned();

    // One participant, from consent to questionnaire, through the JSON API.
    let client = ApiClient::new(&url);
    let mut player = Player::new(client.clone(), PlayOptions::default());
    let played = player
        .play_session(Teacher::Expert, StopRule::default(), &mut ())
        .await
        .expect("a whole session is stored");
    assert!(played.delivered.complete);
    let survey = SurveySubmission {
        answers: answers(4).into_iter().map(Value::from).collect(),
        comment: None,
    };
    let stored = player
        .survey(&played.session(), &survey, &mut ())
        .await
        .expect("the questionnaire is stored");
    assert_eq!(stored.stage, SessionStage::Surveyed);
    let view = client.session(&played.session()).await.unwrap();
    assert_eq!(view.events.len(), played.events);
    assert!(
        folder.path().join("study.db").exists(),
        "the study is in the folder"
    );

    for page in ["/", "/consent"] {
        let (status, content_type, _) = get(&url, page).await;
        assert_eq!(status, StatusCode::OK, "{page}");
        assert!(content_type.starts_with("text/html"), "{page}: {content_type}");
    }

    let mut files = vec![
        ("game.js", "text/javascript"),
        ("site.css", "text/css"),
        ("game.css", "text/css"),
        ("admin.js", "text/javascript"),
    ];
    // The client is git-ignored: embedded only when it had been built.
    let client_built = repository_static().join("pkg/sophie_client_bg.wasm").exists();
    if client_built {
        files.push(("pkg/sophie_client_bg.wasm", "application/wasm"));
        files.push(("pkg/sophie_client.js", "text/javascript"));
    } else {
        let (status, _, _) = get(&url, "/static/pkg/sophie_client_bg.wasm").await;
        assert_eq!(
            status,
            StatusCode::NOT_FOUND,
            "no client was built, none is served"
        );
    }
    for (file, expected_type) in files {
        let (status, content_type, body) = get(&url, &format!("/static/{file}")).await;
        assert_eq!(status, StatusCode::OK, "{file}");
        assert_eq!(content_type, expected_type, "{file}");
        let source = std::fs::read(repository_static().join(file)).unwrap();
        assert!(body == source, "{file}: the embedded bytes are the repository's");
    }

    // A file the browser holds is not sent again.
    let first = reqwest::get(format!("{url}/static/game.js")).await.unwrap();
    let etag = first.headers()[ETAG].clone();
    let again = reqwest::Client::new()
        .get(format!("{url}/static/game.js"))
        .header(IF_NONE_MATCH, etag)
        .send()
        .await
        .unwrap();
    assert_eq!(again.status(), StatusCode::NOT_MODIFIED);
    assert!(again.bytes().await.unwrap().is_empty());

    let (status, content_type, _) = get(&url, "/static/none.js").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert!(
        content_type.starts_with("text/html"),
        "the 404 page: {content_type}"
    );

    let stopped = served.stop().unwrap();
    assert!(stopped.status.success(), "{}", stopped.status);
    let lines: Vec<&str> = stopped.stdout.lines().collect();
    assert_eq!(
        lines.len(),
        2,
        "stdout is the listening and the admin line: {lines:?}"
    );
    assert!(lines[0].starts_with("listening on http://"), "{}", lines[0]);
}

#[tokio::test]
async fn a_static_dir_is_served_from_disk_instead_of_the_embedded_files() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("static");
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::write(folder.join("only.css"), "body { color: teal }").unwrap();
    let served = serve_command(&dir.path().join("study.db"))
        .arg("--static-dir")
        .arg(&folder)
        .start()
        .expect("sophie serve starts");
    let url = served.url();

    let (status, content_type, body) = get(url, "/static/only.css").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(content_type, "text/css");
    assert_eq!(body, b"body { color: teal }");
    // From disk: an edit shows without a rebuild.
    std::fs::write(folder.join("only.css"), "body { color: plum }").unwrap();
    assert_eq!(get(url, "/static/only.css").await.2, b"body { color: plum }");
    // Nothing of the embedded files: the folder is the whole of /static.
    let (status, content_type, _) = get(url, "/static/game.js").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert!(
        content_type.starts_with("text/html"),
        "the 404 page: {content_type}"
    );
}
