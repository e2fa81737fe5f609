//! What changed in the study, as it happens: the live viewer and the admin
//! overview follow it instead of polling. A change is only a signal (which
//! session, what kind); watchers read what changed from the store, so a
//! watcher that falls behind or joins late loses nothing.
//!
//! The signals are per process. With several processes on one PostgreSQL
//! database a change made by another process is not signalled here, so
//! watchers also look again on a tick (`Live::tick`).

use std::time::Duration;

use tokio::sync::{broadcast, watch};

use crate::domain::SessionId;

/// Signals a slow watcher may be behind before it is told it lagged (and
/// reads the store anew).
const BACKLOG: usize = 4096;

/// What happened to a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// A consent created it.
    Created(SessionId),
    /// A batch was stored (its stage may have moved on).
    Batch(SessionId),
    /// Its questionnaire was stored.
    Surveyed(SessionId),
    /// It was withdrawn: every row is gone.
    Withdrawn(SessionId),
}

impl Change {
    pub fn session(self) -> SessionId {
        match self {
            Change::Created(id) | Change::Batch(id) | Change::Surveyed(id) | Change::Withdrawn(id) => id,
        }
    }
}

/// The hub of changes; cheap to clone.
#[derive(Debug, Clone)]
pub struct Live {
    changes: broadcast::Sender<Change>,
    closing: watch::Sender<bool>,
    tick: Duration,
}

impl Live {
    /// `shared_by_processes`: other processes write the same database, so
    /// watchers look again every second as well.
    pub fn new(shared_by_processes: bool) -> Live {
        Live {
            changes: broadcast::channel(BACKLOG).0,
            closing: watch::channel(false).0,
            tick: if shared_by_processes {
                Duration::from_secs(1)
            } else {
                // Nothing changes unsignalled; a rare look costs nothing.
                Duration::from_secs(15)
            },
        }
    }

    /// Signals a change to every watcher (none: nothing happens).
    pub fn publish(&self, change: Change) {
        let _ = self.changes.send(change);
    }

    /// A new watcher's signals, from now on.
    pub fn subscribe(&self) -> Watcher {
        Watcher {
            changes: self.changes.subscribe(),
            closing: self.closing.subscribe(),
            tick: self.tick,
        }
    }

    /// The server is shutting down: every watcher's stream ends, so that
    /// the graceful shutdown does not wait for streams that never finish.
    pub fn close(&self) {
        self.closing.send_replace(true);
    }

    /// Open streams now (for the metrics and tests).
    pub fn watchers(&self) -> usize {
        self.changes.receiver_count()
    }
}

/// One watcher's signals.
#[derive(Debug)]
pub struct Watcher {
    changes: broadcast::Receiver<Change>,
    closing: watch::Receiver<bool>,
    tick: Duration,
}

/// What woke a watcher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    Changed(Change),
    /// Signals were missed (or the tick came): read the store anew.
    LookAgain,
    /// The server is shutting down.
    Closed,
}

impl Watcher {
    /// Drops the signals already queued (a watcher about to read
    /// everything anew).
    pub fn skip_queued(&mut self) {
        while let Ok(_) | Err(broadcast::error::TryRecvError::Lagged(_)) = self.changes.try_recv() {}
    }

    /// Waits for the next signal, the tick, or the shutdown.
    pub async fn next(&mut self) -> Wake {
        if *self.closing.borrow() {
            return Wake::Closed;
        }
        tokio::select! {
            change = self.changes.recv() => match change {
                Ok(change) => Wake::Changed(change),
                Err(broadcast::error::RecvError::Lagged(_)) => Wake::LookAgain,
                Err(broadcast::error::RecvError::Closed) => Wake::Closed,
            },
            _ = self.closing.changed() => Wake::Closed,
            () = tokio::time::sleep(self.tick) => Wake::LookAgain,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_watcher_hears_changes_in_order_and_ends_at_shutdown() {
        let live = Live::new(false);
        let mut watcher = live.subscribe();
        let a = SessionId::new();
        live.publish(Change::Created(a));
        live.publish(Change::Batch(a));
        assert_eq!(watcher.next().await, Wake::Changed(Change::Created(a)));
        assert_eq!(watcher.next().await, Wake::Changed(Change::Batch(a)));
        live.close();
        assert_eq!(watcher.next().await, Wake::Closed);
    }

    #[tokio::test]
    async fn a_watcher_that_falls_behind_is_told_to_look_again() {
        let live = Live::new(false);
        let mut watcher = live.subscribe();
        let a = SessionId::new();
        for _ in 0..BACKLOG + 1 {
            live.publish(Change::Batch(a));
        }
        assert_eq!(watcher.next().await, Wake::LookAgain);
        assert_eq!(live.watchers(), 1);
    }
}
