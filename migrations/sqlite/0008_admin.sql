-- The audit log of the researchers' changes: who (the researcher's name,
-- `admin` for the admin token, and their role), what (`action`), when,
-- which session, and the reason given. Ids are given in the write's turn,
-- one after the largest. `session_id` has no foreign key: a row outlives
-- its session, but a session's deletion (a withdrawal, or a researcher's on
-- a participant's behalf) clears the id from every row, so nothing left
-- names a deleted session.
CREATE TABLE audit_log (
    id         INTEGER PRIMARY KEY,
    at         TEXT NOT NULL,
    researcher TEXT NOT NULL,
    role       TEXT NOT NULL,
    action     TEXT NOT NULL,
    session_id TEXT,
    reason     TEXT NOT NULL DEFAULT '',
    detail     TEXT NOT NULL DEFAULT ''
);
CREATE INDEX audit_log_by_session ON audit_log (session_id);
-- A researcher's preview of a condition, a pilot session, and the study
-- period a session belongs to (a new period archives the sessions before
-- it: kept and exported, out of the counts and the balance). The period in
-- force is the setting `study_period` (1 without one).
ALTER TABLE sessions ADD COLUMN preview INTEGER NOT NULL DEFAULT 0;
ALTER TABLE sessions ADD COLUMN pilot INTEGER NOT NULL DEFAULT 0;
ALTER TABLE sessions ADD COLUMN period BIGINT NOT NULL DEFAULT 1;
