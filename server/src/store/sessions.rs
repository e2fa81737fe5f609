//! Sessions: creation with their assignment, reads by id and token, the log's rows, deletion and exclusion.

use super::*;

impl Store {
    /// Creates a session in one transaction with its assignment: `choose`
    /// gets the counting sessions per enabled condition (finished, or seen
    /// since `counting_since`) as this transaction sees them, and gives the
    /// assignment, or `None` when no condition may take one more (every
    /// condition at its target: the study is complete).
    pub async fn create_session<A: Into<Option<Assignment>>>(
        &self,
        new: NewSession,
        conditions: &[Condition],
        counting_since: Timestamp,
        close_at: Option<u32>,
        choose: impl FnOnce(Vec<(Condition, u64)>) -> A,
    ) -> Result<Creation, StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            if let Some(target) = close_at {
                let completed: i64 = sqlx::query_scalar(AssertSqlSafe(count_completed()))
                    .fetch_one(&mut *tx)
                    .await?;
                if completed >= i64::from(target) {
                    return Ok(Creation::StudyComplete);
                }
            }
            if let Some(recruit) = &new.recruit {
                // One play per platform participant, decided in the same
                // transaction as the session (two consents at once: one wins).
                let first = sqlx::query(
                    "INSERT INTO recruits_seen (platform, participant_hash, first_seen_at) VALUES ($1, $2, $3) \
                     ON CONFLICT (platform, participant_hash) DO NOTHING",
                )
                .bind(recruit.recruit.platform())
                .bind(&recruit.participant_hash)
                .bind(new.now)
                .execute(&mut *tx)
                .await?
                .rows_affected();
                if first == 0 {
                    return Ok(Creation::AlreadyTookPart);
                }
            }
            let sql = format!(
                "SELECT condition, COUNT(*) FROM sessions WHERE {} AND {} GROUP BY condition",
                not_abandoned(1),
                counted()
            );
            let rows: Vec<(Condition, i64)> = sqlx::query_as(AssertSqlSafe(sql))
                .bind(counting_since)
                .fetch_all(&mut *tx)
                .await?;
            let counts = conditions
                .iter()
                .map(|c| {
                    let n = rows
                        .iter()
                        .find(|(condition, _)| condition == c)
                        .map_or(0, |(_, n)| *n);
                    (*c, n as u64)
                })
                .collect();
            let Some(assignment) = choose(counts).into() else {
                return Ok(Creation::StudyComplete);
            };
            let insert = format!(
                "INSERT INTO sessions (id, token_hash, condition, variant, seed, stage, created_at, last_seen_at, \
                 rehearsal, preview, pilot, period, language) \
                 VALUES ($1, $2, $3, $4, $5, 'consented', $6, $6, $7, $8, $9, {CURRENT_PERIOD}, $10)"
            );
            sqlx::query(AssertSqlSafe(insert))
            .bind(new.id)
            .bind(&new.token_hash)
            .bind(assignment.condition)
            .bind(new.variant)
            .bind(new.seed as i64)
            .bind(new.now)
            .bind(new.rehearsal)
            .bind(new.preview)
            .bind(new.pilot)
            .bind(new.language.tag())
            .execute(&mut *tx)
            .await?;
            sqlx::query(
                "INSERT INTO assignments (session_id, assigned_at, policy, counts, candidates, draw, condition, \
                 decided_by) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            )
            .bind(new.id)
            .bind(new.now)
            .bind(assignment.policy)
            .bind(assignment.counts_json())
            .bind(assignment.candidates_json())
            .bind(i64::from(assignment.draw))
            .bind(assignment.condition)
            .bind(&*self.process)
            .execute(&mut *tx)
            .await?;
            if let Some(NewRecruit { recruit, .. }) = &new.recruit {
                sqlx::query(
                    "INSERT INTO recruits (session_id, platform, participant, study, attempt, submit_to) \
                     VALUES ($1, $2, $3, $4, $5, $6)",
                )
                .bind(new.id)
                .bind(recruit.platform())
                .bind(recruit.participant())
                .bind(recruit.study())
                .bind(recruit.attempt())
                .bind(recruit.submit_to())
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
            Ok(Creation::Created(assignment))
        })
    }

    /// Whether a platform's participant (by the keyed hash of its id) has
    /// consented before.
    pub async fn recruit_seen(&self, platform: &str, participant_hash: &str) -> Result<bool, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar::<_, i64>(
                "SELECT COUNT(*) FROM recruits_seen WHERE platform = $1 AND participant_hash = $2",
            )
            .bind(platform)
            .bind(participant_hash)
            .fetch_one(db.readers())
            .await? > 0))
    }

    /// The platform ids of a session, if it came through a platform.
    pub async fn recruit(&self, session_id: &SessionId) -> Result<Option<RecruitRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
                "SELECT platform, participant, study, attempt, submit_to FROM recruits WHERE session_id = $1",
            )
            .bind(session_id)
            .fetch_optional(db.readers())
            .await?))
    }

    /// Every session's platform ids with what the researcher pays on, in
    /// the order sessions were created (`participants.csv`).
    pub fn stream_participants(&self) -> BoxStream<'_, Result<ParticipantRow, StoreError>> {
        const SQL: &str = "SELECT s.id AS session_id, r.platform, r.participant, r.study, r.attempt, \
             s.condition, s.stage, s.created_at, s.surveyed_at, s.excluded, s.preview, s.pilot, s.period, \
             (SELECT e.body FROM events e WHERE e.session_id = s.id AND e.type = 'test_end') AS test_end, \
             (SELECT q.attention_failed FROM questionnaires q WHERE q.session_id = s.id) AS attention_failed \
             FROM recruits r JOIN sessions s ON s.id = r.session_id ORDER BY s.created_at, s.id";
        on_db!(self, db => rows(sqlx::query_as(SQL).fetch(db.readers())))
    }

    pub async fn session(&self, id: &SessionId) -> Result<Option<SessionRow>, StoreError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = $1");
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(id)
            .fetch_optional(db.readers())
            .await?))
    }

    pub async fn session_by_token_hash(&self, hash: &str) -> Result<Option<SessionRow>, StoreError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE token_hash = $1");
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(hash)
            .fetch_optional(db.readers())
            .await?))
    }

    /// The session whose token has this hash (cached: these facts never
    /// change, and a deleted session leaves the cache with its rows).
    pub async fn session_key_by_token_hash(&self, hash: &str) -> Result<Option<SessionKey>, StoreError> {
        if let Some(key) = self.keys.lock().expect("session keys lock").get(hash) {
            return Ok(Some(key.clone()));
        }
        let row: Option<(SessionId, Condition, Variant, i64, Timestamp)> = on_db!(self, db => sqlx::query_as(
            "SELECT id, condition, variant, seed, created_at FROM sessions WHERE token_hash = $1",
        )
        .bind(hash)
        .fetch_optional(db.readers())
        .await?);
        let Some((id, condition, variant, seed, created_at)) = row else {
            return Ok(None);
        };
        let key = SessionKey {
            id,
            condition,
            variant,
            seed: seed as u64,
            created_at: created_at.time(),
        };
        let mut keys = self.keys.lock().expect("session keys lock");
        if keys.len() >= CACHED_KEYS {
            keys.clear();
        }
        keys.insert(hash.to_owned(), key.clone());
        Ok(Some(key))
    }

    /// Notes that the session was seen (it keeps counting for the balance).
    /// Bookkeeping of a read: when the database cannot take a write (full,
    /// read-only, busy) it is skipped, so that a participant can still
    /// resume from the stored log.
    pub async fn touch(&self, id: &SessionId, now: Timestamp) -> Result<(), StoreError> {
        let done = on_db!(self, db => {
            let _turn = db.write_turn().await;
            sqlx::query("UPDATE sessions SET last_seen_at = $1 WHERE id = $2")
                .bind(now)
                .bind(id)
                .execute(db.writer())
                .await
                .map(|_| ())
        });
        match done.map_err(StoreError::from) {
            Ok(()) => Ok(()),
            Err(e) if e.unavailable().is_some() => {
                tracing::warn!(session = %id, error = %e, "not noting that the session was seen");
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    /// The stored events of a session, in order, as JSON.
    pub async fn event_bodies(&self, id: &SessionId) -> Result<Vec<String>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar(EVENT_BODIES)
            .bind(id)
            .fetch_all(db.readers())
            .await?))
    }

    /// The stored events of a session, in order: the JSON body with what the
    /// server added (its receive time and the replayed state).
    pub async fn stored_events(&self, id: &SessionId) -> Result<Vec<StoredEvent>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT body, received_at, state FROM events WHERE session_id = $1 ORDER BY idx",
        )
        .bind(id)
        .fetch_all(db.readers())
        .await?))
    }

    /// A session's stored batches in order of `seq` (for checks of the log).
    pub async fn batch_records(&self, session_id: &SessionId) -> Result<Vec<BatchRecord>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT seq, content_hash, event_count FROM batches WHERE session_id = $1 ORDER BY seq",
        )
        .bind(session_id)
        .fetch_all(db.readers())
        .await?))
    }

    /// How many events a session has stored.
    pub async fn event_count(&self, session_id: &SessionId) -> Result<i64, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar("SELECT COUNT(*) FROM events WHERE session_id = $1")
            .bind(session_id)
            .fetch_one(db.readers())
            .await?))
    }

    /// Withdrawal: deletes the session and every row of it. Returns whether
    /// there was such a session.
    pub async fn delete_session(&self, session_id: &SessionId) -> Result<bool, StoreError> {
        self.delete_session_audited(session_id, None).await
    }

    /// Deletes the session and every row of it, clears its id from the
    /// audit log and, for a researcher's deletion, appends `audit` (which
    /// names no session), all in one transaction. Returns whether there was
    /// such a session (if not, nothing is written).
    pub async fn delete_session_audited(
        &self,
        session_id: &SessionId,
        audit: Option<&AuditEntry>,
    ) -> Result<bool, StoreError> {
        let deleted = on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            for sql in [
                "DELETE FROM recruits WHERE session_id = $1",
                "DELETE FROM annotations WHERE session_id = $1",
                "DELETE FROM events WHERE session_id = $1",
                "DELETE FROM batches WHERE session_id = $1",
                "DELETE FROM surveys WHERE session_id = $1",
                "DELETE FROM survey_answers WHERE session_id = $1",
                "DELETE FROM questionnaires WHERE session_id = $1",
                "DELETE FROM assignments WHERE session_id = $1",
                "UPDATE audit_log SET session_id = NULL WHERE session_id = $1",
            ] {
                sqlx::query(sql).bind(session_id).execute(&mut *tx).await?;
            }
            let deleted = sqlx::query("DELETE FROM sessions WHERE id = $1")
                .bind(session_id)
                .execute(&mut *tx)
                .await?
                .rows_affected();
            if deleted == 0 {
                // Nothing was there: nothing is written (not even the audit row).
                drop(tx);
                0
            } else {
                if let Some(entry) = audit {
                    insert_audit!(tx, entry);
                }
                let turn = tx.commit().await?;
                // SQLite's WAL still holds the session's rows as they were written.
                db.empty_wal(&turn, "a withdrawal").await;
                deleted
            }
        });
        self.keys
            .lock()
            .expect("session keys lock")
            .retain(|_, key| key.id != *session_id);
        Ok(deleted > 0)
    }

    /// Sets or clears a session's exclusion; returns whether the session exists.
    pub async fn set_exclusion(
        &self,
        session_id: &SessionId,
        reason: Option<&str>,
        now: Timestamp,
    ) -> Result<bool, StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            let done = sqlx::query(
                "UPDATE sessions SET excluded = $1, exclusion_reason = $2, excluded_at = $3 WHERE id = $4",
            )
            .bind(reason.is_some())
            .bind(reason)
            .bind(reason.map(|_| now))
            .bind(session_id)
            .execute(db.writer())
            .await?;
            Ok(done.rows_affected() > 0)
        })
    }
}
