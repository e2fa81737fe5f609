//! The log of `sophie serve`, on stderr: `SOPHIE_LOG` filters it (default
//! `info,sqlx=warn`), `SOPHIE_LOG_FORMAT` chooses lines for people (`text`,
//! the default) or one JSON object a line for a log collector (`json`).
//! Both are read here, before the settings, so that loading them is logged.

use tracing_subscriber::EnvFilter;

/// How each log line is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogFormat {
    /// `2026-12-22T08:00:00.123Z  INFO sophie_server::http::request_log: answered request_id=… method=GET …`
    #[default]
    Text,
    /// `{"timestamp":"…","level":"INFO","message":"answered","request_id":"…","method":"GET",…}`,
    /// the event's fields at the top, its `request` span's under `span`.
    Json,
}

/// Why `SOPHIE_LOG_FORMAT` was not understood.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("SOPHIE_LOG_FORMAT is `{0}`: it must be `text` or `json`")]
pub struct LogFormatError(String);

impl LogFormat {
    pub fn parse(text: &str) -> Result<LogFormat, LogFormatError> {
        match text.trim().to_ascii_lowercase().as_str() {
            "" | "text" => Ok(LogFormat::Text),
            "json" => Ok(LogFormat::Json),
            _ => Err(LogFormatError(text.to_owned())),
        }
    }

    /// `SOPHIE_LOG_FORMAT`, `text` if unset.
    pub fn from_env() -> Result<LogFormat, LogFormatError> {
        match std::env::var("SOPHIE_LOG_FORMAT") {
            Ok(text) => LogFormat::parse(&text),
            Err(std::env::VarError::NotPresent) => Ok(LogFormat::Text),
            Err(std::env::VarError::NotUnicode(text)) => {
                Err(LogFormatError(text.to_string_lossy().into_owned()))
            }
        }
    }
}

/// Installs the log for the process (a second call changes nothing).
pub fn init() -> Result<(), LogFormatError> {
    let format = LogFormat::from_env()?;
    let filter = EnvFilter::try_from_env("SOPHIE_LOG").unwrap_or_else(|_| EnvFilter::new("info,sqlx=warn"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder
            .json()
            .flatten_event(true)
            .with_current_span(true)
            .with_span_list(false)
            .try_init(),
    };
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_format_is_text_or_json_and_nothing_else() {
        assert_eq!(LogFormat::parse("json"), Ok(LogFormat::Json));
        assert_eq!(LogFormat::parse(" JSON "), Ok(LogFormat::Json));
        assert_eq!(LogFormat::parse("text"), Ok(LogFormat::Text));
        assert_eq!(LogFormat::parse(""), Ok(LogFormat::Text));
        let refused = LogFormat::parse("xml").unwrap_err();
        assert!(refused.to_string().contains("`xml`"), "{refused}");
    }
}
