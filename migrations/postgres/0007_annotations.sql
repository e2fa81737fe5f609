-- The researcher's coding of a session, as on SQLite: a code of the study
-- file's code book at a step of the log (and the `span` steps after it),
-- with a note. Ids are given by the store, under the study's write lock,
-- after the largest ever given (setting `annotations_last_id`), not by a
-- sequence, so that `sophie db copy` keeps them and later inserts follow on.
CREATE TABLE annotations (
    id         BIGINT PRIMARY KEY,
    session_id TEXT COLLATE "C" NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    step       BIGINT NOT NULL,
    span       BIGINT NOT NULL DEFAULT 0,
    t_ms       BIGINT NOT NULL,
    code       TEXT COLLATE "C" NOT NULL,
    note       TEXT NOT NULL DEFAULT '',
    coder      TEXT COLLATE "C" NOT NULL,
    created_at TEXT COLLATE "C" NOT NULL,
    updated_at TEXT COLLATE "C" NOT NULL
);
CREATE INDEX annotations_by_session ON annotations (session_id, step, id);
