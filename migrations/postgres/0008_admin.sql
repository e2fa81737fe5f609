-- The audit log of the researchers' changes, as on SQLite: who, what,
-- when, which session (cleared when that session is deleted), the reason.
-- Ids are given by the store under the study's write lock, one after the
-- largest, not by a sequence, so that `sophie db copy` keeps them.
CREATE TABLE audit_log (
    id         BIGINT PRIMARY KEY,
    at         TEXT COLLATE "C" NOT NULL,
    researcher TEXT COLLATE "C" NOT NULL,
    role       TEXT COLLATE "C" NOT NULL,
    action     TEXT COLLATE "C" NOT NULL,
    session_id TEXT COLLATE "C",
    reason     TEXT NOT NULL DEFAULT '',
    detail     TEXT NOT NULL DEFAULT ''
);
CREATE INDEX audit_log_by_session ON audit_log (session_id);
-- A preview, a pilot session, and the study period of a session (the
-- setting `study_period` is the one in force, 1 without one).
ALTER TABLE sessions ADD COLUMN preview BOOLEAN NOT NULL DEFAULT FALSE;
ALTER TABLE sessions ADD COLUMN pilot BOOLEAN NOT NULL DEFAULT FALSE;
ALTER TABLE sessions ADD COLUMN period BIGINT NOT NULL DEFAULT 1;
