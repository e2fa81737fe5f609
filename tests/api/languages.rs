//! The participant's language: negotiated per request among the study's
//! languages, remembered from `?lang=`, recorded per session, overridable.

use std::collections::BTreeMap;

use reqwest::header::{ACCEPT_LANGUAGE, CONTENT_LANGUAGE, COOKIE, SET_COOKIE, VARY};
use reqwest::{Method, StatusCode};
use sophie_server::config::StudyConfig;

use crate::helpers::{TestApp, set_cookies, spawn_app, spawn_app_with};

fn bilingual(study: &mut StudyConfig) {
    study.languages = vec!["en".into(), "de".into()];
}

async fn page(app: &TestApp, path: &str, accept: &str) -> reqwest::Response {
    app.request(Method::GET, path)
        .header(ACCEPT_LANGUAGE, accept)
        .send()
        .await
        .unwrap()
}

#[tokio::test]
async fn a_page_speaks_the_offered_language_the_browser_asks_for() {
    let app = spawn_app_with(bilingual).await;
    let german = page(&app, "/", "de-DE,de;q=0.9,en;q=0.5").await;
    assert_eq!(german.headers()[CONTENT_LANGUAGE], "de");
    let vary: Vec<_> = german
        .headers()
        .get_all(VARY)
        .iter()
        .map(|v| v.to_str().unwrap().to_owned())
        .collect();
    assert!(vary.iter().any(|v| v.contains("accept-language")), "{vary:?}");
    let html = german.text().await.unwrap();
    assert!(html.contains("<html lang=\"de\">"), "{html}");
    assert!(html.contains("So funktioniert es"), "{html}");
    assert!(
        html.contains("Bringen Sie Sophie"),
        "the default description, in German: {html}"
    );

    let other = page(&app, "/", "fr-FR,fr;q=0.9").await.text().await.unwrap();
    assert!(
        other.contains("<html lang=\"en\">") && other.contains("How it works"),
        "{other}"
    );
}

#[tokio::test]
async fn a_language_the_study_does_not_offer_is_never_shown() {
    let app = spawn_app().await;
    for path in ["/?lang=de", "/"] {
        let html = page(&app, path, "de").await.text().await.unwrap();
        assert!(html.contains("How it works"), "{path}: {html}");
    }
}

#[tokio::test]
async fn lang_in_the_link_wins_and_is_remembered_by_the_next_pages() {
    let app = spawn_app_with(bilingual).await;
    let chosen = page(&app, "/?lang=de", "en").await;
    let cookies = set_cookies(&chosen);
    assert!(cookies.iter().any(|c| c == "sophie_lang=de"), "{cookies:?}");
    assert!(chosen.text().await.unwrap().contains("So funktioniert es"));

    let consent = app
        .request(Method::GET, "/consent")
        .header(ACCEPT_LANGUAGE, "en")
        .header(COOKIE, "sophie_lang=de")
        .send()
        .await
        .unwrap();
    assert!(consent.headers().get(SET_COOKIE).is_none());
    let html = consent.text().await.unwrap();
    assert!(html.contains("Einwilligung zur Teilnahme"), "{html}");
    assert!(
        html.contains("Teilnahme und Abbruch"),
        "the default form, in German: {html}"
    );
    assert!(html.contains(">Ich stimme zu</button>"), "{html}");
    assert!(html.contains("18 kurze Aussagen"), "{html}");
}

#[tokio::test]
async fn a_session_records_the_language_it_consented_in() {
    let app = spawn_app_with(bilingual).await;
    for cookie in ["sophie_lang=de", "sophie_lang=en"] {
        let response = app.post_form("/consent", cookie, &[("choice", "agree")]).await;
        assert_eq!(response.status(), StatusCode::SEE_OTHER);
    }
    let sessions = app.export("/admin/export/sessions.csv").await;
    let mut languages: Vec<String> = sessions
        .rows
        .iter()
        .map(|r| r[sessions.column("language")].clone())
        .collect();
    languages.sort();
    assert_eq!(languages, ["de", "en"]);
}

#[tokio::test]
async fn error_pages_speak_the_page_s_language() {
    let app = spawn_app_with(bilingual).await;
    let missing = page(&app, "/no-such-page", "de").await;
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
    let html = missing.text().await.unwrap();
    assert!(
        html.contains("Seite nicht gefunden") && html.contains("Zur Startseite der Studie"),
        "{html}"
    );
}

#[tokio::test]
async fn the_study_file_overrides_any_message_in_a_language_it_offers() {
    let app = spawn_app_with(|study| {
        bilingual(study);
        study.texts = BTreeMap::from([(
            "de".to_owned(),
            BTreeMap::from([("intro-begin".to_owned(), "Los geht's".to_owned())]),
        )]);
    })
    .await;
    let german = page(&app, "/", "de").await.text().await.unwrap();
    assert!(german.contains(">Los geht&#x27;s</a>"), "{german}");
    let english = page(&app, "/", "en").await.text().await.unwrap();
    assert!(english.contains(">Begin</a>"), "{english}");
}

#[test]
fn a_study_with_a_language_not_shipped_or_a_text_of_no_message_does_not_start() {
    let mut study = StudyConfig {
        languages: vec!["fr".into()],
        ..StudyConfig::default()
    };
    let error = study.validate().unwrap_err().to_string();
    assert!(error.contains("`fr` is not a shipped language"), "{error}");
    study.languages = vec!["en".into()];
    study.texts = BTreeMap::from([(
        "en".to_owned(),
        BTreeMap::from([("no-such-message".to_owned(), "x".to_owned())]),
    )]);
    let error = study.validate().unwrap_err().to_string();
    assert!(
        error.contains("no-such-message") && error.contains("no such message"),
        "{error}"
    );
}
