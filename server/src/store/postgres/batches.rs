//! PostgreSQL's side of appending event batches, on the batch writer's own
//! connection (its thread drives it with a runtime of its own, so the
//! writer's code is the same on both databases).
//!
//! A group's transaction first locks the rows of all its sessions in one
//! statement, in id order (`SELECT … FOR UPDATE`): another process that
//! appends to one of them waits for the commit and then reads the stored
//! head, so a batch is stored once whichever process receives it, and two
//! processes never wait for each other in a circle. The appended rows are
//! kept in memory until the commit, which writes each table with one
//! statement over arrays (`UNNEST`): a group of a hundred batches costs a
//! handful of round trips, not thousands.

use std::collections::HashMap;

use sqlx::postgres::PgConnectOptions;
use sqlx::{Connection, PgConnection};

use crate::clock::Timestamp;
use crate::domain::{SessionId, SessionStage};
use crate::store::error::StoreError;
use crate::store::log::{CheckedBatch, EVENT_BODIES, LogHead, reached};

/// The batch writer's connection to PostgreSQL.
pub struct PgBatches {
    runtime: tokio::runtime::Runtime,
    options: PgConnectOptions,
    /// `None` after the connection broke: the next transaction reconnects.
    conn: Option<PgConnection>,
}

impl std::fmt::Debug for PgBatches {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PgBatches")
    }
}

impl PgBatches {
    /// Connects lazily, at the first transaction (on the writer's thread).
    pub(in crate::store) fn open(options: PgConnectOptions) -> Result<PgBatches, StoreError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(StoreError::Thread)?;
        Ok(PgBatches {
            runtime,
            options,
            conn: None,
        })
    }

    /// Begins a transaction, connecting first if there is no connection.
    pub fn transaction(&mut self) -> Result<PgBatchTx<'_>, StoreError> {
        let PgBatches {
            runtime,
            options,
            conn,
        } = self;
        let link = match conn {
            Some(link) => link,
            None => conn.insert(runtime.block_on(PgConnection::connect_with(options))?),
        };
        if let Err(e) = runtime.block_on(sqlx::query("BEGIN").execute(&mut *link)) {
            *conn = None;
            return Err(e.into());
        }
        Ok(PgBatchTx {
            runtime,
            conn,
            heads: HashMap::new(),
            stored: HashMap::new(),
            rows: Rows::default(),
            open: true,
        })
    }
}

/// The rows of a group, column by column, as `UNNEST` takes them.
#[derive(Debug, Default)]
struct Rows {
    // events
    session_id: Vec<String>,
    idx: Vec<i64>,
    seq: Vec<i64>,
    kind: Vec<&'static str>,
    step: Vec<i64>,
    t_ms: Vec<i64>,
    body: Vec<String>,
    received_at: Vec<String>,
    state: Vec<String>,
    trial: Vec<i64>,
    transition: Vec<Option<&'static str>>,
    seen: Vec<Option<bool>>,
    stage: Vec<&'static str>,
    // batches
    batch_session: Vec<String>,
    batch_seq: Vec<i64>,
    batch_hash: Vec<String>,
    batch_events: Vec<i64>,
    batch_received: Vec<String>,
}

/// What the group's appends to a session set beside its head: when it
/// was last seen, and when it first reached each stage.
#[derive(Debug, Clone, Copy)]
struct Moved {
    now: Timestamp,
    reached: [Option<Timestamp>; 3],
}

/// A write transaction of the batch writer; nothing of it is visible to
/// others until [`PgBatchTx::commit`], and dropping it rolls it back.
pub struct PgBatchTx<'c> {
    runtime: &'c tokio::runtime::Runtime,
    conn: &'c mut Option<PgConnection>,
    /// The heads of the sessions locked by this transaction, as its
    /// appends have moved them on.
    heads: HashMap<SessionId, LogHead>,
    /// Sessions appended to in this transaction (their new heads are in
    /// `heads`).
    stored: HashMap<SessionId, Moved>,
    rows: Rows,
    /// Neither committed nor rolled back yet.
    open: bool,
}

const LOCK_HEADS: &str = "SELECT id, next_seq, event_count, stage FROM sessions WHERE id = ANY($1) \
     ORDER BY id FOR UPDATE";

impl PgBatchTx<'_> {
    fn run<T>(
        &mut self,
        work: impl AsyncFnOnce(&mut PgConnection) -> Result<T, sqlx::Error>,
    ) -> Result<T, StoreError> {
        let conn = self.conn.as_mut().ok_or(StoreError::WriterStopped)?;
        match self.runtime.block_on(work(conn)) {
            Ok(value) => Ok(value),
            Err(e) => {
                if matches!(
                    e,
                    sqlx::Error::Io(_) | sqlx::Error::Protocol(_) | sqlx::Error::Tls(_)
                ) {
                    // The connection is gone: the next transaction makes another.
                    *self.conn = None;
                    self.open = false;
                }
                Err(e.into())
            }
        }
    }

    pub fn lock_heads(&mut self, session_ids: &[SessionId]) -> Result<(), StoreError> {
        let ids: Vec<String> = session_ids
            .iter()
            .filter(|id| !self.heads.contains_key(id))
            .map(ToString::to_string)
            .collect();
        if ids.is_empty() {
            return Ok(());
        }
        let rows: Vec<(SessionId, i64, i64, SessionStage)> =
            self.run(async |c| sqlx::query_as(LOCK_HEADS).bind(&ids).fetch_all(c).await)?;
        for (id, next_seq, event_count, stage) in rows {
            self.heads.insert(
                id,
                LogHead {
                    next_seq,
                    event_count,
                    stage,
                },
            );
        }
        Ok(())
    }

    pub fn head(&mut self, session_id: &SessionId) -> Result<Option<LogHead>, StoreError> {
        if let Some(head) = self.heads.get(session_id) {
            return Ok(Some(*head));
        }
        self.lock_heads(std::slice::from_ref(session_id))?;
        Ok(self.heads.get(session_id).copied())
    }

    pub fn stored_batch(
        &mut self,
        session_id: &SessionId,
        seq: i64,
    ) -> Result<Option<(String, i64)>, StoreError> {
        let id = session_id.to_string();
        let rows = &self.rows;
        let pending =
            (0..rows.batch_seq.len()).find(|&i| rows.batch_session[i] == id && rows.batch_seq[i] == seq);
        if let Some(i) = pending {
            return Ok(Some((rows.batch_hash[i].clone(), rows.batch_events[i])));
        }
        self.run(async |c| {
            sqlx::query_as("SELECT content_hash, event_count FROM batches WHERE session_id = $1 AND seq = $2")
                .bind(&id)
                .bind(seq)
                .fetch_optional(c)
                .await
        })
    }

    pub fn event_bodies(&mut self, session_id: &SessionId) -> Result<Vec<String>, StoreError> {
        let id = session_id.to_string();
        let mut bodies: Vec<String> =
            self.run(async |c| sqlx::query_scalar(EVENT_BODIES).bind(&id).fetch_all(c).await)?;
        let rows = &self.rows;
        bodies.extend(
            (0..rows.body.len())
                .filter(|&i| rows.session_id[i] == id)
                .map(|i| rows.body[i].clone()),
        );
        Ok(bodies)
    }

    pub fn append(
        &mut self,
        session_id: &SessionId,
        head: LogHead,
        content_hash: &str,
        now: Timestamp,
        checked: &CheckedBatch,
    ) -> Result<(), StoreError> {
        let id = session_id.to_string();
        let received = now.to_string();
        let rows = &mut self.rows;
        for (i, e) in checked.events.iter().enumerate() {
            rows.session_id.push(id.clone());
            rows.idx.push(head.event_count + i as i64);
            rows.seq.push(head.next_seq);
            rows.kind.push(e.kind);
            rows.step.push(e.step);
            rows.t_ms.push(e.t_ms);
            rows.body.push(e.body.clone());
            rows.received_at.push(received.clone());
            rows.state.push(e.state.clone());
            rows.trial.push(e.trial);
            rows.transition.push(e.transition);
            rows.seen.push(e.seen);
            rows.stage.push(e.stage.name());
        }
        let accepted = checked.events.len() as i64;
        rows.batch_session.push(id);
        rows.batch_seq.push(head.next_seq);
        rows.batch_hash.push(content_hash.to_owned());
        rows.batch_events.push(accepted);
        rows.batch_received.push(received);
        let moved = LogHead {
            next_seq: head.next_seq + 1,
            event_count: head.event_count + accepted,
            stage: checked.stage,
        };
        self.heads.insert(*session_id, moved);
        let reached_now = reached(checked.stage, now);
        let entry = self.stored.entry(*session_id).or_insert(Moved {
            now,
            reached: [None; 3],
        });
        entry.now = now;
        for (first, now) in entry.reached.iter_mut().zip(reached_now) {
            *first = first.or(now);
        }
        Ok(())
    }

    pub fn commit(mut self) -> Result<(), StoreError> {
        let rows = std::mem::take(&mut self.rows);
        let sessions = std::mem::take(&mut self.stored);
        let text = |t: Option<Timestamp>| t.map(|t| t.to_string());
        let mut ids = Vec::with_capacity(sessions.len());
        let mut next_seq = Vec::with_capacity(sessions.len());
        let mut event_count = Vec::with_capacity(sessions.len());
        let mut stage = Vec::with_capacity(sessions.len());
        let mut seen_at = Vec::with_capacity(sessions.len());
        let [mut started, mut ready, mut tested] = [(); 3].map(|_| Vec::with_capacity(sessions.len()));
        for (id, moved) in &sessions {
            let head = self.heads[id];
            ids.push(id.to_string());
            next_seq.push(head.next_seq);
            event_count.push(head.event_count);
            stage.push(head.stage.name());
            seen_at.push(moved.now.to_string());
            started.push(text(moved.reached[0]));
            ready.push(text(moved.reached[1]));
            tested.push(text(moved.reached[2]));
        }
        self.run(async |c| {
            if !rows.session_id.is_empty() {
                sqlx::query(
                    "INSERT INTO events (session_id, idx, seq, type, step, t_ms, body, received_at, state, \
                     trial, transition, seen, stage) SELECT * FROM UNNEST($1::text[], $2::int8[], \
                     $3::int8[], $4::text[], $5::int8[], $6::int8[], $7::text[], $8::text[], $9::text[], \
                     $10::int8[], $11::text[], $12::bool[], $13::text[])",
                )
                .bind(&rows.session_id)
                .bind(&rows.idx)
                .bind(&rows.seq)
                .bind(&rows.kind)
                .bind(&rows.step)
                .bind(&rows.t_ms)
                .bind(&rows.body)
                .bind(&rows.received_at)
                .bind(&rows.state)
                .bind(&rows.trial)
                .bind(&rows.transition)
                .bind(&rows.seen)
                .bind(&rows.stage)
                .execute(&mut *c)
                .await?;
            }
            if !rows.batch_session.is_empty() {
                sqlx::query(
                    "INSERT INTO batches (session_id, seq, content_hash, event_count, received_at) \
                     SELECT * FROM UNNEST($1::text[], $2::int8[], $3::text[], $4::int8[], $5::text[])",
                )
                .bind(&rows.batch_session)
                .bind(&rows.batch_seq)
                .bind(&rows.batch_hash)
                .bind(&rows.batch_events)
                .bind(&rows.batch_received)
                .execute(&mut *c)
                .await?;
            }
            if !ids.is_empty() {
                sqlx::query(
                    "UPDATE sessions s SET next_seq = u.next_seq, event_count = u.event_count, \
                     stage = u.stage, last_seen_at = u.seen_at, \
                     started_at = COALESCE(s.started_at, u.started), ready_at = COALESCE(s.ready_at, u.ready), \
                     tested_at = COALESCE(s.tested_at, u.tested) \
                     FROM UNNEST($1::text[], $2::int8[], $3::int8[], $4::text[], $5::text[], $6::text[], \
                     $7::text[], $8::text[]) AS u(id, next_seq, event_count, stage, seen_at, started, ready, tested) \
                     WHERE s.id = u.id",
                )
                .bind(&ids)
                .bind(&next_seq)
                .bind(&event_count)
                .bind(&stage)
                .bind(&seen_at)
                .bind(&started)
                .bind(&ready)
                .bind(&tested)
                .execute(&mut *c)
                .await?;
            }
            sqlx::query("COMMIT").execute(&mut *c).await?;
            Ok(())
        })?;
        self.open = false;
        Ok(())
    }
}

impl Drop for PgBatchTx<'_> {
    fn drop(&mut self) {
        if self.open {
            self.open = false;
            // A failed statement leaves the transaction aborted; roll back so
            // that the connection can begin the next one.
            if self
                .run(async |c| sqlx::query("ROLLBACK").execute(c).await)
                .is_err()
            {
                *self.conn = None;
            }
        }
    }
}
