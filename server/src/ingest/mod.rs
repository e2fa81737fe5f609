//! The batch writer: one thread appends every event batch, on a
//! connection of its own. Batches that arrive while a transaction is being
//! written go into the next one together (group commit), and each session's
//! replay is kept in memory between its batches, so a batch costs its own
//! events and never a replay of the whole log. A batch is answered only
//! after the commit that stored it; a refused batch stores nothing.
//!
//! The rules of a batch (idempotency by `(session, seq)`, no gaps, nothing
//! after the test, replay through `shared`) are decided here, inside the
//! transaction; the SQL is the store's ([`BatchTx`]). The transaction holds
//! the logs of its sessions (SQLite's write lock; on PostgreSQL, their rows),
//! so a cached replay is used only when it is at the stored head: another
//! process that appended meanwhile moved the head, and the log is reloaded. The writer is a thread,
//! not a task, because its work is all database and replay: no await
//! between statements, and the async runtime's threads stay free for HTTP.

pub mod batch;

use std::collections::HashMap;

use prometheus_client::metrics::histogram::Histogram;
use shared::{Condition, Replay, SessionConfig, World};
use tokio::sync::{mpsc, oneshot};

use crate::clock::Timestamp;
use crate::domain::{SessionId, SessionStage};
use crate::store::{BatchConnection, BatchTx, Store, StoreError};
use batch::{Batch, LogError};

/// Batches written in one transaction at most.
const MAX_GROUP: usize = 256;
/// Batches waiting for the writer at most; beyond, handlers wait their turn.
const QUEUE: usize = 8192;
/// Sessions whose replay is kept between batches. Beyond, the cache starts
/// over; a session missing from it is replayed from the database once.
const CACHED_SESSIONS: usize = 20_000;

/// A batch to append, as the handler parsed it.
#[derive(Debug)]
pub struct Append {
    pub session_id: SessionId,
    pub world: &'static World,
    pub condition: Condition,
    /// The session's game: its seed drives the agent that replay re-runs.
    pub config: SessionConfig,
    /// Re-run the agent (always, but in a rehearsal that measures its cost).
    pub verify_choices: bool,
    pub seq: i64,
    pub batch: Batch,
    /// Events the session may store at most.
    pub events_per_session: u32,
    /// The server's receive time.
    pub now: Timestamp,
}

/// A batch the store holds: just appended, or recognised as a re-send.
pub use shared::api::BatchAccepted as Appended;

/// Why a batch was not appended; nothing of it was stored.
#[derive(Debug, thiserror::Error)]
pub enum AppendError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("no such session")]
    NoSession,
    #[error("batch {seq} was already stored with other content")]
    Conflict { seq: i64 },
    #[error("the next batch must have seq {expected}, not {got}: send the missing batches first")]
    Gap { expected: i64, got: i64 },
    #[error("the session's log is complete: the test has ended")]
    Closed,
    #[error("the session has stored {stored} events; {cap} is the most it may store")]
    SessionFull { stored: i64, cap: u32 },
    #[error("the batch does not follow from the log")]
    Rejected(#[from] LogError),
}

/// The handle on the batch writer; cheap to clone.
#[derive(Debug, Clone)]
pub struct BatchWriter {
    queue: mpsc::Sender<Job>,
}

#[derive(Debug)]
struct Job {
    append: Append,
    reply: oneshot::Sender<Result<Appended, AppendError>>,
}

impl BatchWriter {
    /// Starts the writer thread on its own connection. It ends when the
    /// last handle is dropped, after answering every batch it was given.
    /// Each commit's count of batches goes into `commit_sizes` (`/metrics`).
    pub fn start(store: &Store, commit_sizes: Histogram) -> Result<BatchWriter, StoreError> {
        let mut connection = store.batch_connection()?;
        let (queue, jobs) = mpsc::channel(QUEUE);
        std::thread::Builder::new()
            .name("batch-writer".into())
            .spawn(move || run(&mut connection, jobs, &commit_sizes))
            .map_err(StoreError::Thread)?;
        Ok(BatchWriter { queue })
    }

    /// Batches waiting for the writer now (not those of the group it is writing).
    pub fn queued(&self) -> usize {
        self.queue.max_capacity() - self.queue.capacity()
    }

    /// Appends a batch; answers once it is committed (or refused).
    pub async fn append(&self, append: Append) -> Result<Appended, AppendError> {
        let (reply, answer) = oneshot::channel();
        self.queue
            .send(Job { append, reply })
            .await
            .map_err(|_| StoreError::WriterStopped)?;
        answer.await.map_err(|_| StoreError::WriterStopped)?
    }
}

/// A session's replay after its last stored batch.
#[derive(Debug, Clone)]
struct Cached {
    next_seq: i64,
    replay: Replay<'static>,
}

fn run(connection: &mut BatchConnection, mut jobs: mpsc::Receiver<Job>, commit_sizes: &Histogram) {
    let mut cache: HashMap<SessionId, Cached> = HashMap::new();
    let mut group = Vec::with_capacity(MAX_GROUP);
    while let Some(first) = jobs.blocking_recv() {
        group.push(first);
        while group.len() < MAX_GROUP {
            match jobs.try_recv() {
                Ok(job) => group.push(job),
                Err(_) => break,
            }
        }
        commit_group(connection, &mut cache, &mut group, commit_sizes);
    }
}

/// Writes `group` in one transaction and answers each job. If the
/// transaction fails, each batch is tried alone, so that one batch's
/// failure is not its neighbours'.
fn commit_group(
    connection: &mut BatchConnection,
    cache: &mut HashMap<SessionId, Cached>,
    group: &mut Vec<Job>,
    commit_sizes: &Histogram,
) {
    let appends: Vec<&Append> = group.iter().map(|job| &job.append).collect();
    match write(connection, cache, &appends) {
        Ok((results, replays)) => {
            commit_sizes.observe(group.len() as f64);
            remember(cache, replays);
            for (job, result) in group.drain(..).zip(results) {
                let _ = job.reply.send(result);
            }
        }
        Err(error) if group.len() == 1 => {
            let job = group.pop().expect("one job");
            let _ = job.reply.send(Err(error.into()));
        }
        Err(error) => {
            tracing::warn!(
                batches = group.len(),
                %error,
                "a group of batches failed; writing them one by one"
            );
            for job in group.drain(..) {
                let result = match write(connection, cache, &[&job.append]) {
                    Ok((mut results, replays)) => {
                        commit_sizes.observe(1.0);
                        remember(cache, replays);
                        results.pop().expect("one result")
                    }
                    Err(error) => Err(error.into()),
                };
                let _ = job.reply.send(result);
            }
        }
    }
}

/// Keeps the replays of sessions that may send more batches.
fn remember(cache: &mut HashMap<SessionId, Cached>, replays: HashMap<SessionId, Cached>) {
    if cache.len() + replays.len() > CACHED_SESSIONS {
        cache.clear();
    }
    for (id, cached) in replays {
        if SessionStage::from(cached.replay.stage()).finished() {
            cache.remove(&id);
        } else {
            cache.insert(id, cached);
        }
    }
}

type Written = (Vec<Result<Appended, AppendError>>, HashMap<SessionId, Cached>);

/// One transaction for the whole group: each batch's answer, and the
/// replays it moved on. A failure of the database fails the whole
/// transaction (nothing is stored).
fn write(
    connection: &mut BatchConnection,
    cache: &HashMap<SessionId, Cached>,
    appends: &[&Append],
) -> Result<Written, StoreError> {
    let mut tx = connection.transaction()?;
    let mut sessions: Vec<SessionId> = appends.iter().map(|a| a.session_id).collect();
    sessions.sort_unstable();
    sessions.dedup();
    tx.lock_heads(&sessions)?;
    let mut moved: HashMap<SessionId, Cached> = HashMap::new();
    let mut results = Vec::with_capacity(appends.len());
    for append in appends {
        match append_one(&mut tx, cache, &mut moved, append) {
            Err(AppendError::Store(error)) => return Err(error),
            result => results.push(result),
        }
    }
    tx.commit()?;
    Ok((results, moved))
}

fn append_one(
    tx: &mut BatchTx<'_>,
    cache: &HashMap<SessionId, Cached>,
    moved: &mut HashMap<SessionId, Cached>,
    append: &Append,
) -> Result<Appended, AppendError> {
    let id = &append.session_id;
    let head = tx.head(id)?.ok_or(AppendError::NoSession)?;
    if append.seq < head.next_seq {
        let (hash, count) = tx.stored_batch(id, append.seq)?.ok_or_else(|| {
            StoreError::Corrupt(format!("session {id} has no batch {} below next_seq", append.seq))
        })?;
        return if hash == append.batch.hash {
            Ok(Appended {
                accepted: count as usize,
                duplicate: true,
                next_seq: head.next_seq as u64,
                stage: head.stage,
            })
        } else {
            Err(AppendError::Conflict { seq: append.seq })
        };
    }
    if head.stage.finished() {
        return Err(AppendError::Closed);
    }
    if append.seq != head.next_seq {
        return Err(AppendError::Gap {
            expected: head.next_seq,
            got: append.seq,
        });
    }
    if head.event_count + append.batch.events.len() as i64 > i64::from(append.events_per_session) {
        return Err(AppendError::SessionFull {
            stored: head.event_count,
            cap: append.events_per_session,
        });
    }
    let known = moved
        .get(id)
        .or_else(|| cache.get(id))
        .filter(|cached| cached.next_seq == head.next_seq);
    let mut replay = match known {
        Some(cached) => cached.replay.clone(),
        None => {
            let config = append.verify_choices.then_some(&append.config);
            batch::replay_stored(append.world, append.condition, config, &tx.event_bodies(id)?)?
        }
    };
    let checked = batch::check(&mut replay, &append.batch)?;
    tx.append(id, head, &append.batch.hash, append.now, &checked)?;
    let next_seq = head.next_seq + 1;
    moved.insert(*id, Cached { next_seq, replay });
    Ok(Appended {
        accepted: checked.events.len(),
        duplicate: false,
        next_seq: next_seq as u64,
        stage: checked.stage,
    })
}
