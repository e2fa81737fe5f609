-- The researcher's coding of a session: a code of the study file's code
-- book at a step of the log (and the `span` steps after it), with a note.
-- `t_ms` is the log's time at `step`, computed by the server. Deleted with
-- the session on withdrawal. Ids are given by the store, in the write's
-- turn, after the largest ever given (setting `annotations_last_id`), so a
-- deleted id is not given again and a copy keeps them on either database.
CREATE TABLE annotations (
    id         INTEGER PRIMARY KEY,
    session_id TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    step       BIGINT NOT NULL,
    span       BIGINT NOT NULL DEFAULT 0,
    t_ms       BIGINT NOT NULL,
    code       TEXT NOT NULL,
    note       TEXT NOT NULL DEFAULT '',
    coder      TEXT NOT NULL,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL
);
CREATE INDEX annotations_by_session ON annotations (session_id, step, id);
