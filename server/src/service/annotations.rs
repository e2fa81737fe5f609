//! The researcher's annotations ("coding") of stored sessions: a code of
//! the study file's code book (`[annotations]`) at a step of a session's
//! log, over `span` steps after it, with a note and who coded it.
//!
//! Step k is the moment right after the session's k-th action (the k-th
//! `action` event, whose own `step` is k − 1, since an event's `step`
//! counts the actions before it); step 0 is the log's first event. The
//! annotation's `t_ms` is that event's, computed here from the stored log,
//! never sent; `step + span` must be within the log too. An empty log has
//! no step. Each write decides on the log inside its transaction, so a
//! refused one stores nothing.

use std::collections::BTreeSet;

use serde::Serialize;
use shared::Condition;

use crate::domain::SessionId;
use crate::service::Services;
use crate::store::StoreError;
use crate::store::annotations::{AnnotationFields, AnnotationRow, LogSteps};

/// The longest note, in characters.
pub const NOTE_LIMIT: usize = 2_000;

/// The longest coder's name, in characters.
pub const CODER_LIMIT: usize = 100;

/// Why an annotation was not stored, changed, listed or deleted.
#[derive(Debug, thiserror::Error)]
pub enum AnnotationError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("no session `{0}`")]
    SessionNotFound(String),
    #[error("`{0}` is not a code of the study's code book (GET /admin/api/codebook lists them)")]
    UnknownCode(String),
    #[error("step {step} is beyond the session's log, which has {actions} actions")]
    StepBeyondLog { step: u64, actions: usize },
    #[error("step {step} + span {span} is beyond the session's log, which has {actions} actions")]
    SpanBeyondLog { step: u64, span: u64, actions: usize },
    #[error("the note is longer than {NOTE_LIMIT} characters")]
    NoteTooLong,
    #[error("the coder must be named, in at most {CODER_LIMIT} characters")]
    InvalidCoder,
    #[error("no annotation `{0}`")]
    AnnotationNotFound(String),
}

/// A new annotation as the researcher sends it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewAnnotation {
    pub step: u32,
    pub span: u32,
    pub code: String,
    pub note: String,
    pub coder: String,
}

/// A change of an annotation: what is `None` stays as it is.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AnnotationEdit {
    pub step: Option<u32>,
    pub span: Option<u32>,
    pub code: Option<String>,
    pub note: Option<String>,
    pub coder: Option<String>,
}

/// The coder, trimmed: named, and not too long.
fn coder(text: &str) -> Result<String, AnnotationError> {
    let coder = text.trim();
    if coder.is_empty() || coder.chars().count() > CODER_LIMIT {
        return Err(AnnotationError::InvalidCoder);
    }
    Ok(coder.to_owned())
}

fn note(text: &str) -> Result<String, AnnotationError> {
    if text.chars().count() > NOTE_LIMIT {
        return Err(AnnotationError::NoteTooLong);
    }
    Ok(text.to_owned())
}

/// The log's time at `step`, and the check that `step + span` is in the log.
fn t_ms_at(log: &LogSteps, step: u32, span: u32) -> Result<i64, AnnotationError> {
    let actions = log.action_t_ms.len();
    let t_ms = match step {
        0 => log.first_t_ms,
        k => log.action_t_ms.get(k as usize - 1).copied(),
    };
    let Some(t_ms) = t_ms else {
        return Err(AnnotationError::StepBeyondLog {
            step: step.into(),
            actions,
        });
    };
    if u64::from(step) + u64::from(span) > actions as u64 {
        return Err(AnnotationError::SpanBeyondLog {
            step: step.into(),
            span: span.into(),
            actions,
        });
    }
    Ok(t_ms)
}

/// The fields of an annotation whose step and span are checked against
/// the log, and its code (`check_code`) against the code book.
fn checked(
    services: &Services,
    log: &LogSteps,
    new: NewAnnotation,
    check_code: bool,
) -> Result<AnnotationFields, AnnotationError> {
    let code = new.code.trim();
    if check_code && services.study.annotations.get(code).is_none() {
        return Err(AnnotationError::UnknownCode(new.code));
    }
    Ok(AnnotationFields {
        t_ms: t_ms_at(log, new.step, new.span)?,
        step: new.step.into(),
        span: new.span.into(),
        code: code.to_owned(),
        note: new.note,
        coder: new.coder,
    })
}

/// The session id of a path: a text that is no session id names no session.
fn session_id(id: &str) -> Result<SessionId, AnnotationError> {
    id.parse()
        .map_err(|_| AnnotationError::SessionNotFound(id.to_owned()))
}

/// The annotation id of a path: a text that is no id names no annotation.
fn annotation_id(id: &str) -> Result<i64, AnnotationError> {
    id.parse::<i64>()
        .ok()
        .filter(|n| *n > 0)
        .ok_or_else(|| AnnotationError::AnnotationNotFound(id.to_owned()))
}

/// A session's annotations, by step then id.
pub async fn list(services: &Services, session: &str) -> Result<Vec<AnnotationRow>, AnnotationError> {
    let id = session_id(session)?;
    if services.store.session(&id).await?.is_none() {
        return Err(AnnotationError::SessionNotFound(session.to_owned()));
    }
    Ok(services.store.session_annotations(&id).await?)
}

/// Annotates a stored session.
pub async fn create(
    services: &Services,
    session: &str,
    new: NewAnnotation,
) -> Result<AnnotationRow, AnnotationError> {
    let new = NewAnnotation {
        coder: coder(&new.coder)?,
        note: note(&new.note)?,
        ..new
    };
    let id = session_id(session)?;
    services
        .store
        .insert_annotation(&id, services.clock.timestamp(), |log| {
            let log = log.ok_or_else(|| AnnotationError::SessionNotFound(session.to_owned()))?;
            checked(services, &log, new, true)
        })
        .await
}

/// Changes an annotation, checked again against its session's log; its
/// code against the code book only when the change names one (a code the
/// study file has since dropped stays on a changed note).
pub async fn edit(
    services: &Services,
    annotation: &str,
    edit: AnnotationEdit,
) -> Result<AnnotationRow, AnnotationError> {
    let id = annotation_id(annotation)?;
    let new_coder = edit.coder.as_deref().map(coder).transpose()?;
    let new_note = edit.note.as_deref().map(note).transpose()?;
    let check_code = edit.code.is_some();
    services
        .store
        .update_annotation(id, services.clock.timestamp(), |stored, log| {
            let whole = NewAnnotation {
                step: edit.step.unwrap_or(stored.step as u32),
                span: edit.span.unwrap_or(stored.span as u32),
                code: edit.code.unwrap_or_else(|| stored.code.clone()),
                note: new_note.unwrap_or_else(|| stored.note.clone()),
                coder: new_coder.unwrap_or_else(|| stored.coder.clone()),
            };
            checked(services, &log, whole, check_code)
        })
        .await?
        .ok_or_else(|| AnnotationError::AnnotationNotFound(annotation.to_owned()))
}

/// Deletes an annotation.
pub async fn delete(services: &Services, annotation: &str) -> Result<(), AnnotationError> {
    let id = annotation_id(annotation)?;
    if !services.store.delete_annotation(id).await? {
        return Err(AnnotationError::AnnotationNotFound(annotation.to_owned()));
    }
    Ok(())
}

/// One condition's annotations of a code.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ConditionCount {
    pub condition: Condition,
    pub annotations: i64,
    /// Sessions with at least one annotation of the code.
    pub sessions: i64,
}

/// A code's annotations per condition.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct CodeCounts {
    pub code: String,
    /// The code book's; empty for a stored code the code book no longer has.
    pub description: String,
    /// In the order of the table's conditions.
    pub by_condition: Vec<ConditionCount>,
}

/// The analysis' "Annotations" table: for each code, per condition, the
/// annotations and the sessions coded (excluded sessions left out).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct AnnotationTable {
    pub conditions: Vec<Condition>,
    /// The code book's codes in its order, then stored codes it no longer has.
    pub codes: Vec<CodeCounts>,
}

/// The annotations counted per code and condition.
pub async fn counts(services: &Services, conditions: &[Condition]) -> Result<AnnotationTable, StoreError> {
    let stored = services.store.annotation_counts().await?;
    let book = &services.study.annotations.codes;
    let mut codes: Vec<(String, String)> = book
        .iter()
        .map(|e| (e.code.clone(), e.description.clone()))
        .collect();
    let others: BTreeSet<&str> = stored
        .iter()
        .map(|c| c.code.as_str())
        .filter(|c| book.iter().all(|e| e.code != *c))
        .collect();
    codes.extend(others.into_iter().map(|c| (c.to_owned(), String::new())));
    let codes = codes
        .into_iter()
        .map(|(code, description)| CodeCounts {
            by_condition: conditions
                .iter()
                .map(|&condition| {
                    let found = stored.iter().find(|c| c.condition == condition && c.code == code);
                    ConditionCount {
                        condition,
                        annotations: found.map_or(0, |c| c.annotations),
                        sessions: found.map_or(0, |c| c.sessions),
                    }
                })
                .collect(),
            code,
            description,
        })
        .collect();
    Ok(AnnotationTable {
        conditions: conditions.to_vec(),
        codes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(first: Option<i64>, actions: &[i64]) -> LogSteps {
        LogSteps {
            first_t_ms: first,
            action_t_ms: actions.to_vec(),
        }
    }

    #[test]
    fn a_step_is_the_moment_after_that_many_actions_and_its_span_stays_in_the_log() {
        let log = log(Some(5), &[100, 900, 1700]);
        assert_eq!(t_ms_at(&log, 0, 0).unwrap(), 5);
        assert_eq!(t_ms_at(&log, 1, 2).unwrap(), 100);
        assert_eq!(t_ms_at(&log, 3, 0).unwrap(), 1700);
        assert!(matches!(
            t_ms_at(&log, 4, 0),
            Err(AnnotationError::StepBeyondLog { step: 4, actions: 3 })
        ));
        assert!(matches!(
            t_ms_at(&log, 2, 2),
            Err(AnnotationError::SpanBeyondLog { span: 2, .. })
        ));
        assert!(matches!(
            t_ms_at(&log, u32::MAX, u32::MAX),
            Err(AnnotationError::StepBeyondLog { .. })
        ));
    }

    #[test]
    fn an_empty_log_has_no_step() {
        assert!(matches!(
            t_ms_at(&log(None, &[]), 0, 0),
            Err(AnnotationError::StepBeyondLog { step: 0, actions: 0 })
        ));
        assert_eq!(t_ms_at(&log(Some(0), &[]), 0, 0).unwrap(), 0);
    }

    #[test]
    fn a_coder_is_named_in_at_most_a_hundred_characters_and_a_note_in_two_thousand() {
        assert_eq!(coder("  ada ").unwrap(), "ada");
        for bad in ["", "   ", &"x".repeat(101)] {
            assert!(
                matches!(coder(bad), Err(AnnotationError::InvalidCoder)),
                "{bad:?}"
            );
        }
        assert!(coder(&"é".repeat(100)).is_ok());
        assert!(note(&"é".repeat(2000)).is_ok());
        assert!(matches!(
            note(&"x".repeat(2001)),
            Err(AnnotationError::NoteTooLong)
        ));
    }

    #[test]
    fn an_id_that_is_not_one_names_nothing() {
        for bad in ["0", "-1", "x", "0123456789abcdef", ""] {
            assert!(matches!(
                annotation_id(bad),
                Err(AnnotationError::AnnotationNotFound(_))
            ));
        }
        assert_eq!(annotation_id("7").unwrap(), 7);
        assert!(matches!(
            session_id("not-an-id"),
            Err(AnnotationError::SessionNotFound(_))
        ));
    }
}
