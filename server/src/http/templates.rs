//! The server-rendered pages: minijinja templates compiled into the binary
//! (from `server/templates/`), so the server needs no template files at run
//! time. Every template is HTML and every value is HTML-escaped: participant
//! text (comments, addresses, reasons) can never become markup. The two
//! `|safe` are `play.html`'s `data-config` and `data-strings`, the server's
//! own JSON escaped by [`json_attribute`]. Every participant-facing word is
//! `t("id", ...)`, the catalogue's message in the page's language
//! (`crate::locale`).

use std::sync::LazyLock;

use minijinja::value::Kwargs;
use minijinja::{AutoEscape, Environment, Value};

macro_rules! templates {
    ($($name:literal),* $(,)?) => {
        [$(($name, include_str!(concat!("../../templates/", $name)))),*]
    };
}

static TEMPLATES: [(&str, &str); 18] = templates![
    "base.html",
    "message.html",
    "intro.html",
    "consent.html",
    "play.html",
    "survey.html",
    "raffle.html",
    "thanks.html",
    "withdraw.html",
    "mturk_submit.html",
    "admin.html",
    "admin_login.html",
    "analysis.html",
    "sessions.html",
    "session.html",
    "admin_audit.html",
    "admin_search.html",
    "admin_result.html",
];

static ENV: LazyLock<Environment<'static>> = LazyLock::new(|| {
    let mut env = Environment::new();
    // Not left to the file name: every template escapes for HTML.
    env.set_auto_escape_callback(|_| AutoEscape::Html);
    env.add_filter("counts", counts);
    env.add_function("t", translate);
    for (name, source) in TEMPLATES {
        env.add_template(name, source)
            .expect("the built-in templates parse");
    }
    env
});

/// What the frame of every page shows besides its content.
#[derive(Debug, Clone, Default)]
pub struct Frame {
    /// The study's name (`title`), on every page, error pages included.
    pub study_name: std::sync::Arc<str>,
    /// The study's logo beside its name (`static_files::LOGO_PATH`).
    pub logo: bool,
}

tokio::task_local! {
    static FRAME: Frame;
}

/// Runs `future` with `frame` as every page's frame (set per request by `http::language`).
pub async fn framed<F: std::future::Future>(frame: Frame, future: F) -> F::Output {
    FRAME.scope(frame, future).await
}

/// The other languages the study offers, each named in itself, for the
/// header's choice (none when the study has one).
fn language_choice() -> Vec<Value> {
    let page = crate::locale::current();
    let offered = page.texts.offered();
    if offered.len() < 2 {
        return Vec::new();
    }
    offered
        .iter()
        .filter(|&&l| l != page.language)
        .map(|l| minijinja::context! { tag => l.tag(), name => l.endonym() })
        .collect()
}

/// Renders a template with a context (`minijinja::context!` or any
/// serialisable value), and `base`: the path prefix every absolute link
/// starts with (`http::prefix`; `""` without a `public_url`).
pub fn render(name: &str, context: impl Into<Value>) -> Result<String, minijinja::Error> {
    // Safe as it is: a prefix holds only letters, digits and `-._~%/` (`config::PublicUrl`).
    let base = Value::from_safe_string(crate::http::prefix::current().to_string());
    let lang = crate::locale::current().language.tag();
    let frame = FRAME.try_with(Clone::clone).unwrap_or_default();
    let (logo, study_name) = (frame.logo, frame.study_name.to_string());
    let languages = language_choice();
    ENV.get_template(name)?
        .render(minijinja::context! { base, lang, logo, study_name, languages, ..context.into() })
}

/// `t("id", name=value, ...)`: the catalogue's message in the page's
/// language (`crate::locale`), escaped like every value.
fn translate(id: &str, kwargs: Kwargs) -> Result<String, minijinja::Error> {
    let values: Vec<(&str, Value)> = kwargs
        .args()
        .map(|name| Ok((name, kwargs.get::<Value>(name)?)))
        .collect::<Result<_, minijinja::Error>>()?;
    let args: Vec<crate::locale::Arg<'_>> = values
        .iter()
        .map(|(name, value)| {
            let fluent = match (value.as_i64(), value.as_str()) {
                (Some(n), _) => n.into(),
                (None, Some(text)) => text.to_owned().into(),
                (None, None) => value.to_string().into(),
            };
            (*name, fluent)
        })
        .collect();
    Ok(crate::locale::tr_with(id, &args))
}

/// An assignment's counts or candidates as stored (`{"baseline": 3, ...}`,
/// `["baseline", ...]`) as words: `baseline 3 · guidance 2`, `baseline,
/// guidance`; any other text as it is.
fn counts(text: &str) -> String {
    let name = |v: &serde_json::Value| v.as_str().map_or_else(|| v.to_string(), str::to_owned);
    match serde_json::from_str::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(map)) => map
            .iter()
            .map(|(condition, n)| format!("{condition} {n}"))
            .collect::<Vec<_>>()
            .join(" · "),
        Ok(serde_json::Value::Array(items)) => items.iter().map(name).collect::<Vec<_>>().join(", "),
        _ => text.to_owned(),
    }
}

/// JSON for a single-quoted HTML attribute (`data-config='...'`): the
/// characters that could end the attribute or start markup are escaped.
pub fn json_attribute(value: &serde_json::Value) -> String {
    value
        .to_string()
        .replace('&', "&amp;")
        .replace('\'', "&#39;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_template_parses() {
        for name in [
            "intro.html",
            "play.html",
            "survey.html",
            "admin.html",
            "message.html",
        ] {
            assert!(ENV.get_template(name).is_ok(), "{name}");
        }
    }

    #[test]
    fn every_value_is_escaped_in_every_template() {
        let payload = "<script>alert(1)</script>";
        let html = render(
            "message.html",
            minijinja::context! { title => payload, message => payload, study_title => payload },
        )
        .unwrap();
        assert!(!html.contains(payload), "{html}");
        assert!(
            html.contains("&lt;script&gt;alert(1)&lt;&#x2f;script&gt;"),
            "{html}"
        );
        for (name, _) in TEMPLATES {
            let template = ENV.get_template(name).unwrap();
            let escaped = template
                .render(minijinja::context! { title => payload })
                .unwrap_or_default();
            assert!(!escaped.contains(payload), "{name}");
        }
    }

    #[test]
    fn no_template_marks_participant_text_safe() {
        for (name, source) in TEMPLATES {
            for (i, _) in source.match_indices("|safe") {
                assert!(
                    source[..i].ends_with("config_json") || source[..i].ends_with("strings_json"),
                    "{name}: only play.html's config_json and strings_json may be |safe"
                );
            }
        }
    }

    #[test]
    fn json_in_an_attribute_cannot_end_it() {
        let v = serde_json::json!({"a": "it's <b>"});
        assert_eq!(json_attribute(&v), r#"{"a":"it&#39;s &lt;b&gt;"}"#);
    }
}
