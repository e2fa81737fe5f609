//! The server-rendered pages: minijinja templates compiled into the binary
//! (from `server/templates/`), so the server needs no template files at run
//! time. HTML is escaped automatically.

use std::sync::LazyLock;

use minijinja::{Environment, Value};

macro_rules! templates {
    ($($name:literal),* $(,)?) => {
        [$(($name, include_str!(concat!("../templates/", $name)))),*]
    };
}

static ENV: LazyLock<Environment<'static>> = LazyLock::new(|| {
    let mut env = Environment::new();
    for (name, source) in templates![
        "base.html",
        "message.html",
        "intro.html",
        "consent.html",
        "play.html",
        "survey.html",
        "raffle.html",
        "thanks.html",
        "withdraw.html",
        "admin.html",
        "admin_login.html",
        "analysis.html",
    ] {
        env.add_template(name, source)
            .expect("the built-in templates parse");
    }
    env
});

/// Renders a template with a context (`minijinja::context!` or any
/// serialisable value).
pub fn render(name: &str, context: impl Into<Value>) -> Result<String, minijinja::Error> {
    ENV.get_template(name)?.render(context)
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
    fn json_in_an_attribute_cannot_end_it() {
        let v = serde_json::json!({"a": "it's <b>"});
        assert_eq!(json_attribute(&v), r#"{"a":"it&#39;s &lt;b&gt;"}"#);
    }
}
