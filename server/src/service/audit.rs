//! The researchers' changes, each with its audit row: exclusion and its
//! undoing, deletion on a participant's behalf, a new study period; and
//! the row of a change made elsewhere (a raffle draw, an annotation).
//! Who made a change is the signed-in researcher ([`Actor`]); a viewer
//! never gets here (`http::auth::admin_gate` refuses their changes).

use crate::clock::Timestamp;
use crate::config::Role;
use crate::domain::{ExclusionReason, SessionId};
use crate::service::Services;
use crate::service::live::Change;
use crate::store::{AuditEntry, StoreError};

/// Who makes a change.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Actor {
    pub researcher: String,
    pub role: Role,
}

/// What a researcher changed: the `action` column of `audit.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Exclude,
    Restore,
    Delete,
    RaffleDraw,
    NewPeriod,
    AnnotationAdd,
    AnnotationEdit,
    AnnotationDelete,
}

impl Action {
    pub const ALL: [Action; 8] = [
        Action::Exclude,
        Action::Restore,
        Action::Delete,
        Action::RaffleDraw,
        Action::NewPeriod,
        Action::AnnotationAdd,
        Action::AnnotationEdit,
        Action::AnnotationDelete,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Action::Exclude => "exclude",
            Action::Restore => "restore",
            Action::Delete => "delete",
            Action::RaffleDraw => "raffle_draw",
            Action::NewPeriod => "new_period",
            Action::AnnotationAdd => "annotation_add",
            Action::AnnotationEdit => "annotation_edit",
            Action::AnnotationDelete => "annotation_delete",
        }
    }
}

/// The longest reason of a deletion, in characters (as an exclusion's).
const REASON_LIMIT: usize = 1000;

impl Actor {
    /// The audit row of `action` by this researcher now.
    pub fn entry(
        &self,
        at: Timestamp,
        action: Action,
        session_id: Option<SessionId>,
        reason: &str,
        detail: String,
    ) -> AuditEntry {
        AuditEntry {
            at,
            researcher: self.researcher.clone(),
            role: self.role.name(),
            action: action.name(),
            session_id,
            reason: reason.to_owned(),
            detail,
        }
    }
}

/// Why an exclusion, a restoration or a deletion was not made.
#[derive(Debug, thiserror::Error)]
pub enum ChangeError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("no session `{0}`")]
    NoSession(String),
    #[error("{0}")]
    Reason(String),
}

/// The session id a text names: one that is no session id names no session.
fn session_of(id: &str) -> Result<SessionId, ChangeError> {
    id.parse().map_err(|_| ChangeError::NoSession(id.to_owned()))
}

/// Excludes a session from analyses (it stays in the exports, flagged).
pub async fn exclude(
    services: &Services,
    actor: &Actor,
    id: &str,
    reason: &str,
) -> Result<(SessionId, ExclusionReason), ChangeError> {
    let reason = ExclusionReason::parse(reason).map_err(ChangeError::Reason)?;
    let session_id = session_of(id)?;
    let entry = actor.entry(
        services.clock.timestamp(),
        Action::Exclude,
        Some(session_id),
        reason.as_str(),
        String::new(),
    );
    if !services
        .store
        .set_exclusion_audited(&session_id, Some(reason.as_str()), &entry)
        .await?
    {
        return Err(ChangeError::NoSession(id.to_owned()));
    }
    Ok((session_id, reason))
}

/// Undoes an exclusion; a reason is optional (kept in the audit log).
pub async fn restore(
    services: &Services,
    actor: &Actor,
    id: &str,
    reason: &str,
) -> Result<SessionId, ChangeError> {
    let reason = optional_reason(reason)?;
    let session_id = session_of(id)?;
    let entry = actor.entry(
        services.clock.timestamp(),
        Action::Restore,
        Some(session_id),
        reason,
        String::new(),
    );
    if !services
        .store
        .set_exclusion_audited(&session_id, None, &entry)
        .await?
    {
        return Err(ChangeError::NoSession(id.to_owned()));
    }
    Ok(session_id)
}

/// A participant's withdrawal made by a researcher on their behalf: the
/// session and everything of it are deleted exactly as the participant's
/// own withdrawal deletes them (the files' bytes included), and its id is
/// cleared from the audit log. The audit row keeps who, when and the
/// reason, and names no session (nothing left may name it).
pub async fn delete(
    services: &Services,
    actor: &Actor,
    id: &str,
    reason: &str,
) -> Result<SessionId, ChangeError> {
    let reason = optional_reason(reason)?;
    if reason.is_empty() {
        return Err(ChangeError::Reason(
            "a deletion needs a reason (say who asked, and how)".into(),
        ));
    }
    let session_id = session_of(id)?;
    let entry = actor.entry(
        services.clock.timestamp(),
        Action::Delete,
        None,
        reason,
        "a session deleted on its participant's behalf".to_owned(),
    );
    if !services
        .store
        .delete_session_audited(&session_id, Some(&entry))
        .await?
    {
        return Err(ChangeError::NoSession(id.to_owned()));
    }
    services.live.publish(Change::Withdrawn(session_id));
    tracing::info!("a session was deleted by a researcher");
    Ok(session_id)
}

/// Starts a new study period: the sessions so far are archived (kept,
/// exported with their period) and leave the counts and the balance.
pub async fn new_period(services: &Services, actor: &Actor, reason: &str) -> Result<i64, ChangeError> {
    let reason = optional_reason(reason)?;
    let entry = actor.entry(
        services.clock.timestamp(),
        Action::NewPeriod,
        None,
        reason,
        String::new(),
    );
    let period = services.store.start_period(&entry).await?;
    tracing::info!(period, "a new study period began");
    Ok(period)
}

/// Records a change the store made without its audit row (a draw, an
/// annotation). A failure here is logged: the change itself is stored.
pub async fn record(
    services: &Services,
    actor: &Actor,
    action: Action,
    session_id: Option<SessionId>,
    detail: String,
) {
    let entry = actor.entry(services.clock.timestamp(), action, session_id, "", detail);
    if let Err(e) = services.store.record_audit(&entry).await {
        tracing::error!(action = action.name(), error = %e, "an audit row was not stored");
    }
}

/// A reason that may be blank, trimmed, at most [`REASON_LIMIT`] characters.
fn optional_reason(text: &str) -> Result<&str, ChangeError> {
    let text = text.trim();
    if text.chars().count() > REASON_LIMIT {
        return Err(ChangeError::Reason(format!(
            "a reason is at most {REASON_LIMIT} characters"
        )));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_action_has_its_own_name() {
        let mut names: Vec<&str> = Action::ALL.iter().map(|a| a.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), Action::ALL.len());
    }

    #[test]
    fn a_reason_over_the_limit_is_refused_and_a_blank_one_is_empty() {
        assert_eq!(optional_reason("  ").unwrap(), "");
        assert!(optional_reason(&"x".repeat(REASON_LIMIT + 1)).is_err());
        assert_eq!(optional_reason(" pilot done ").unwrap(), "pilot done");
    }
}
