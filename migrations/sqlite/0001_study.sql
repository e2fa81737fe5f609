-- The study's tables. Plain SQL that PostgreSQL shares, except where marked
-- (SQLite's WITHOUT ROWID). Times are UTC ISO-8601 text with milliseconds
-- ("2026-12-15T08:20:30.123Z"), so they sort and compare as text.

-- Server settings kept across restarts (the generated admin token).
CREATE TABLE settings (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);

-- One row per participant session. No IP address, no user agent.
CREATE TABLE sessions (
    id               TEXT PRIMARY KEY,
    token_hash       TEXT NOT NULL UNIQUE,
    condition        TEXT NOT NULL,
    variant          TEXT NOT NULL,
    seed             BIGINT NOT NULL,
    stage            TEXT NOT NULL,
    next_seq         BIGINT NOT NULL DEFAULT 0,
    event_count      BIGINT NOT NULL DEFAULT 0,
    created_at       TEXT NOT NULL,
    last_seen_at     TEXT NOT NULL,
    started_at       TEXT,
    ready_at         TEXT,
    tested_at        TEXT,
    surveyed_at      TEXT,
    raffle_entered   BOOLEAN NOT NULL DEFAULT FALSE,
    excluded         BOOLEAN NOT NULL DEFAULT FALSE,
    exclusion_reason TEXT,
    excluded_at      TEXT
);
CREATE INDEX sessions_by_condition ON sessions (condition, stage, last_seen_at);

-- The audit of each assignment: what the assignment saw and drew.
CREATE TABLE assignments (
    session_id  TEXT PRIMARY KEY REFERENCES sessions (id) ON DELETE CASCADE,
    assigned_at TEXT NOT NULL,
    policy      TEXT NOT NULL,
    counts      TEXT NOT NULL,
    candidates  TEXT NOT NULL,
    draw        BIGINT NOT NULL,
    condition   TEXT NOT NULL
);
CREATE INDEX assignments_by_time ON assignments (assigned_at);

-- Each accepted batch, once: (session, seq) is the idempotency key.
CREATE TABLE batches (
    session_id   TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    seq          BIGINT NOT NULL,
    content_hash TEXT NOT NULL,
    event_count  BIGINT NOT NULL,
    received_at  TEXT NOT NULL,
    PRIMARY KEY (session_id, seq)
);

-- The event log, with what the server derived by replay.
CREATE TABLE events (
    session_id  TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    idx         BIGINT NOT NULL,
    seq         BIGINT NOT NULL,
    type        TEXT NOT NULL,
    step        BIGINT NOT NULL,
    t_ms        BIGINT NOT NULL,
    body        TEXT NOT NULL,
    received_at TEXT NOT NULL,
    state       TEXT NOT NULL,
    trial       BIGINT NOT NULL,
    transition  TEXT,
    seen        BOOLEAN,
    stage       TEXT NOT NULL,
    PRIMARY KEY (session_id, idx)
);

CREATE TABLE surveys (
    session_id   TEXT PRIMARY KEY REFERENCES sessions (id) ON DELETE CASCADE,
    submitted_at TEXT NOT NULL,
    q1  SMALLINT NOT NULL CHECK (q1  BETWEEN 1 AND 7),
    q2  SMALLINT NOT NULL CHECK (q2  BETWEEN 1 AND 7),
    q3  SMALLINT NOT NULL CHECK (q3  BETWEEN 1 AND 7),
    q4  SMALLINT NOT NULL CHECK (q4  BETWEEN 1 AND 7),
    q5  SMALLINT NOT NULL CHECK (q5  BETWEEN 1 AND 7),
    q6  SMALLINT NOT NULL CHECK (q6  BETWEEN 1 AND 7),
    q7  SMALLINT NOT NULL CHECK (q7  BETWEEN 1 AND 7),
    q8  SMALLINT NOT NULL CHECK (q8  BETWEEN 1 AND 7),
    q9  SMALLINT NOT NULL CHECK (q9  BETWEEN 1 AND 7),
    q10 SMALLINT NOT NULL CHECK (q10 BETWEEN 1 AND 7),
    q11 SMALLINT NOT NULL CHECK (q11 BETWEEN 1 AND 7),
    q12 SMALLINT NOT NULL CHECK (q12 BETWEEN 1 AND 7),
    q13 SMALLINT NOT NULL CHECK (q13 BETWEEN 1 AND 7),
    q14 SMALLINT NOT NULL CHECK (q14 BETWEEN 1 AND 7),
    q15 SMALLINT NOT NULL CHECK (q15 BETWEEN 1 AND 7),
    q16 SMALLINT NOT NULL CHECK (q16 BETWEEN 1 AND 7),
    q17 SMALLINT NOT NULL CHECK (q17 BETWEEN 1 AND 7),
    q18 SMALLINT NOT NULL CHECK (q18 BETWEEN 1 AND 7),
    comment      TEXT NOT NULL DEFAULT ''
);

-- Raffle entries can never be joined to participant data: a random id, no
-- session id, no time finer than the day, and (SQLite) no rowid that would
-- keep the order of insertion. PostgreSQL: drop WITHOUT ROWID.
CREATE TABLE raffle_entries (
    id         TEXT PRIMARY KEY,
    email      TEXT NOT NULL UNIQUE,
    tickets    INTEGER NOT NULL,
    entered_on TEXT NOT NULL
) WITHOUT ROWID;

-- Every draw, with its seed, so that anyone can repeat it.
CREATE TABLE raffle_draws (
    id        TEXT PRIMARY KEY,
    drawn_at  TEXT NOT NULL,
    seed      TEXT NOT NULL,
    requested INTEGER NOT NULL,
    entries   INTEGER NOT NULL,
    tickets   INTEGER NOT NULL,
    winners   TEXT NOT NULL
);
