//! The frame of every page: the study's name, its logo, the choice of
//! language.

use reqwest::header::CONTENT_TYPE;
use reqwest::{Method, StatusCode};
use sophie_server::config::{ServerSettings, Settings, StudyConfig};
use sophie_server::startup::Application;

use crate::helpers::{spawn_app_with, spawn_app_with_server};

/// Not a real image: the server sends a logo's bytes as they are.
const LOGO: &[u8] = b"\x89PNG\r\n\x1a\n a logo";

#[tokio::test]
async fn a_study_s_logo_is_beside_its_name_on_every_page_and_served_as_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lab.png");
    std::fs::write(&path, LOGO).unwrap();
    for embedded in [true, false] {
        let path = path.clone();
        let app = spawn_app_with_server(
            |server| {
                if embedded {
                    server.static_dir = None;
                }
            },
            |study| {
                study.title = "The Lab's Kitchen".into();
                study.logo = Some(path);
            },
        )
        .await;
        for page in ["/", "/consent", "/withdraw", "/no-such-page"] {
            let html = app
                .request(Method::GET, page)
                .send()
                .await
                .unwrap()
                .text()
                .await
                .unwrap();
            assert!(
                html.contains("<img class=\"logo\" src=\"/static/study-logo\" alt=\"\"><span>The Lab&#x27;s Kitchen</span>"),
                "{page}: {html}"
            );
        }
        let logo = app
            .request(Method::GET, "/static/study-logo")
            .send()
            .await
            .unwrap();
        assert_eq!(logo.status(), StatusCode::OK);
        assert_eq!(logo.headers()[CONTENT_TYPE], "image/png");
        assert_eq!(&logo.bytes().await.unwrap()[..], LOGO);
    }
}

#[tokio::test]
async fn without_a_logo_the_page_names_the_study_alone_and_there_is_no_logo_to_fetch() {
    let app = spawn_app_with(|_| {}).await;
    let html = app
        .request(Method::GET, "/")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(!html.contains("class=\"logo\""), "{html}");
    let logo = app
        .request(Method::GET, "/static/study-logo")
        .send()
        .await
        .unwrap();
    assert_eq!(logo.status(), StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn a_logo_that_is_not_an_image_too_large_or_missing_stops_the_server_saying_why() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("logo.txt");
    std::fs::write(&text, "hello").unwrap();
    let study = StudyConfig {
        logo: Some(text),
        ..StudyConfig::default()
    };
    let error = study.validate().unwrap_err().to_string();
    assert!(error.contains("logo.txt") && error.contains(".png"), "{error}");

    let large = dir.path().join("large.png");
    std::fs::write(&large, vec![0u8; sophie_server::config::LOGO_LIMIT + 1]).unwrap();
    let missing = dir.path().join("missing.svg");
    for (path, says) in [
        (large, "bytes; a logo may have at most"),
        (missing, "missing.svg"),
    ] {
        let settings = Settings {
            server: ServerSettings {
                addr: ([127, 0, 0, 1], 0).into(),
                db: dir.path().join("study.db").into(),
                ..ServerSettings::default()
            },
            study: StudyConfig {
                logo: Some(path),
                ..StudyConfig::default()
            },
        };
        let error = Application::build(settings)
            .await
            .err()
            .expect("refused")
            .to_string();
        assert!(error.contains(says), "{error}");
    }
}

#[tokio::test]
async fn a_study_of_several_languages_offers_the_others_in_their_own_names() {
    let app = spawn_app_with(|study| study.languages = vec!["en".into(), "de".into()]).await;
    let html = app
        .request(Method::GET, "/")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        html.contains("<a href=\"?lang=de\" lang=\"de\" hreflang=\"de\">Deutsch</a>"),
        "{html}"
    );
    assert!(
        !html.contains(">English</a>"),
        "not the page's own language: {html}"
    );
    let single = spawn_app_with(|_| {}).await;
    let html = single
        .request(Method::GET, "/")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(!html.contains("?lang="), "{html}");
}
