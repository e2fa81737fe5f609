//! The batch writer: one task appends every event batch. Batches that
//! arrive while a transaction is being written go into the next one
//! together (group commit), and each session's replay is kept in memory
//! between its batches, so a batch costs its own events and never a replay
//! of the whole log. A batch is answered only after the commit that stored
//! it; a refused batch stores nothing.
//!
//! The rules of a batch (idempotency by `(session, seq)`, no gaps, nothing
//! after the test, replay through `shared`) are decided here, inside the
//! transaction; the SQL is the store's ([`BatchTx`]).

use std::collections::HashMap;

use shared::{Condition, Replay, World};
use tokio::sync::{mpsc, oneshot};

use crate::domain::SessionStage;
use crate::log::{self, Batch, LogError};
use crate::store::{LogHead, NewBatch, Store, StoreError};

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
    pub session_id: String,
    pub world: &'static World,
    pub condition: Condition,
    pub seq: i64,
    pub batch: Batch,
    /// The server's receive time (UTC, ISO 8601).
    pub now: String,
}

/// A batch the store holds: just appended, or recognised as a re-send.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Appended {
    pub accepted: usize,
    pub duplicate: bool,
    pub next_seq: i64,
    pub stage: SessionStage,
}

/// Why a batch was not appended; nothing of it was stored.
#[derive(Debug, thiserror::Error)]
pub enum AppendError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("no such session")]
    NoSession,
    #[error("batch {seq} was already stored with other content")]
    Conflict { seq: i64 },
    #[error("the next batch is {expected}, not {got}")]
    Gap { expected: i64, got: i64 },
    #[error("the session's log is complete")]
    Closed,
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
    /// Starts the writer task on the current runtime. It ends when the last
    /// handle is dropped, after answering every batch it was given.
    pub fn start(store: Store) -> BatchWriter {
        let (queue, jobs) = mpsc::channel(QUEUE);
        tokio::spawn(run(store, jobs));
        BatchWriter { queue }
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

async fn run(store: Store, mut jobs: mpsc::Receiver<Job>) {
    let mut cache: HashMap<String, Cached> = HashMap::new();
    let mut group = Vec::with_capacity(MAX_GROUP);
    while jobs.recv_many(&mut group, MAX_GROUP).await > 0 {
        commit_group(&store, &mut cache, &mut group).await;
    }
}

/// Writes `group` in one transaction and answers each job. If the
/// transaction fails, each batch is tried alone, so that one batch's
/// failure is not its neighbours'.
async fn commit_group(store: &Store, cache: &mut HashMap<String, Cached>, group: &mut Vec<Job>) {
    let appends: Vec<&Append> = group.iter().map(|job| &job.append).collect();
    match write(store, cache, &appends).await {
        Ok((results, replays)) => {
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
                "a group of {} batches failed ({error}); writing them one by one",
                group.len()
            );
            for job in group.drain(..) {
                let result = match write(store, cache, &[&job.append]).await {
                    Ok((mut results, replays)) => {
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
fn remember(cache: &mut HashMap<String, Cached>, replays: HashMap<String, Cached>) {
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

type Written = (Vec<Result<Appended, AppendError>>, HashMap<String, Cached>);

/// One transaction for the whole group: each batch's answer, and the
/// replays it moved on. The decisions are made in memory, in arrival order,
/// against the heads read at the start (and moved by earlier batches of the
/// group); the rows are then written with a few statements for the whole
/// group. A failure of the database fails the transaction: nothing is stored.
async fn write(
    store: &Store,
    cache: &HashMap<String, Cached>,
    appends: &[&Append],
) -> Result<Written, StoreError> {
    let mut tx = store.begin_batches().await?;
    let mut ids: Vec<&str> = appends.iter().map(|a| a.session_id.as_str()).collect();
    ids.sort_unstable();
    ids.dedup();
    let mut heads = tx.heads(&ids).await?;
    let resent: Vec<(&str, i64)> = appends
        .iter()
        .filter(|a| heads.get(&a.session_id).is_some_and(|h| a.seq < h.next_seq))
        .map(|a| (a.session_id.as_str(), a.seq))
        .collect();
    let mut stored = match resent.is_empty() {
        true => HashMap::new(),
        false => tx.stored_batches(&resent).await?,
    };
    let mut moved: HashMap<String, Cached> = HashMap::new();
    let mut results = Vec::with_capacity(appends.len());
    let mut new_batches = Vec::with_capacity(appends.len());
    for append in appends {
        let id = append.session_id.as_str();
        let Some(head) = heads.get(id).copied() else {
            results.push(Err(AppendError::NoSession));
            continue;
        };
        if append.seq < head.next_seq {
            let (hash, count) = stored.get(&(id.to_owned(), append.seq)).ok_or_else(|| {
                StoreError::Corrupt(format!("session {id} has no batch {} below next_seq", append.seq))
            })?;
            results.push(if *hash == append.batch.hash {
                Ok(Appended {
                    accepted: *count as usize,
                    duplicate: true,
                    next_seq: head.next_seq,
                    stage: head.stage,
                })
            } else {
                Err(AppendError::Conflict { seq: append.seq })
            });
            continue;
        }
        if head.stage.finished() {
            results.push(Err(AppendError::Closed));
            continue;
        }
        if append.seq != head.next_seq {
            results.push(Err(AppendError::Gap {
                expected: head.next_seq,
                got: append.seq,
            }));
            continue;
        }
        let known = moved
            .get(id)
            .or_else(|| cache.get(id))
            .filter(|cached| cached.next_seq == head.next_seq);
        // A session not in memory has no batch earlier in this group, so the
        // database holds its whole log.
        let mut replay = match known {
            Some(cached) => cached.replay.clone(),
            None => match log::replay_stored(append.world, append.condition, &tx.event_bodies(id).await?) {
                Ok(replay) => replay,
                Err(e) => {
                    results.push(Err(e.into()));
                    continue;
                }
            },
        };
        let checked = match log::check(&mut replay, &append.batch) {
            Ok(checked) => checked,
            Err(e) => {
                results.push(Err(e.into()));
                continue;
            }
        };
        let appended = Appended {
            accepted: checked.events.len(),
            duplicate: false,
            next_seq: head.next_seq + 1,
            stage: checked.stage,
        };
        heads.insert(
            id.to_owned(),
            LogHead {
                next_seq: appended.next_seq,
                event_count: head.event_count + appended.accepted as i64,
                stage: appended.stage,
            },
        );
        stored.insert(
            (id.to_owned(), head.next_seq),
            (append.batch.hash.clone(), appended.accepted as i64),
        );
        moved.insert(
            id.to_owned(),
            Cached {
                next_seq: appended.next_seq,
                replay,
            },
        );
        new_batches.push(NewBatch {
            session_id: id,
            head,
            content_hash: &append.batch.hash,
            now: &append.now,
            checked,
        });
        results.push(Ok(appended));
    }
    if !new_batches.is_empty() {
        tx.append(&new_batches).await?;
    }
    tx.commit().await?;
    Ok((results, moved))
}
