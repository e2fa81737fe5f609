-- The study's tables on PostgreSQL: the same tables and columns as
-- `migrations/sqlite/` (a test compares them), in PostgreSQL's types.
-- Every integer is BIGINT (the server reads them as 64-bit), and every text
-- compares byte by byte (COLLATE "C"), as SQLite's text does, so that ids
-- and times sort the same on both databases and the exports match. Times
-- are UTC ISO-8601 text with milliseconds, as on SQLite.

CREATE TABLE settings (
    key   TEXT COLLATE "C" PRIMARY KEY,
    value TEXT NOT NULL
);

-- One row per participant session. No IP address, no user agent.
CREATE TABLE sessions (
    id               TEXT COLLATE "C" PRIMARY KEY,
    token_hash       TEXT COLLATE "C" NOT NULL UNIQUE,
    condition        TEXT COLLATE "C" NOT NULL,
    variant          TEXT COLLATE "C" NOT NULL,
    seed             BIGINT NOT NULL,
    stage            TEXT COLLATE "C" NOT NULL,
    next_seq         BIGINT NOT NULL DEFAULT 0,
    event_count      BIGINT NOT NULL DEFAULT 0,
    created_at       TEXT COLLATE "C" NOT NULL,
    last_seen_at     TEXT COLLATE "C" NOT NULL,
    started_at       TEXT COLLATE "C",
    ready_at         TEXT COLLATE "C",
    tested_at        TEXT COLLATE "C",
    surveyed_at      TEXT COLLATE "C",
    raffle_entered   BOOLEAN NOT NULL DEFAULT FALSE,
    excluded         BOOLEAN NOT NULL DEFAULT FALSE,
    exclusion_reason TEXT,
    excluded_at      TEXT COLLATE "C"
);
CREATE INDEX sessions_by_condition ON sessions (condition, stage, last_seen_at);

-- The audit of each assignment: what the assignment saw and drew.
CREATE TABLE assignments (
    session_id  TEXT COLLATE "C" PRIMARY KEY REFERENCES sessions (id) ON DELETE CASCADE,
    assigned_at TEXT COLLATE "C" NOT NULL,
    policy      TEXT NOT NULL,
    counts      TEXT NOT NULL,
    candidates  TEXT NOT NULL,
    draw        BIGINT NOT NULL,
    condition   TEXT COLLATE "C" NOT NULL
);
CREATE INDEX assignments_by_time ON assignments (assigned_at);

-- Each accepted batch, once: (session, seq) is the idempotency key.
CREATE TABLE batches (
    session_id   TEXT COLLATE "C" NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    seq          BIGINT NOT NULL,
    content_hash TEXT NOT NULL,
    event_count  BIGINT NOT NULL,
    received_at  TEXT COLLATE "C" NOT NULL,
    PRIMARY KEY (session_id, seq)
);

-- The event log, with what the server derived by replay.
CREATE TABLE events (
    session_id  TEXT COLLATE "C" NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    idx         BIGINT NOT NULL,
    seq         BIGINT NOT NULL,
    type        TEXT NOT NULL,
    step        BIGINT NOT NULL,
    t_ms        BIGINT NOT NULL,
    body        TEXT NOT NULL,
    received_at TEXT COLLATE "C" NOT NULL,
    state       TEXT NOT NULL,
    trial       BIGINT NOT NULL,
    transition  TEXT,
    seen        BOOLEAN,
    stage       TEXT NOT NULL,
    PRIMARY KEY (session_id, idx)
);

CREATE TABLE surveys (
    session_id   TEXT COLLATE "C" PRIMARY KEY REFERENCES sessions (id) ON DELETE CASCADE,
    submitted_at TEXT COLLATE "C" NOT NULL,
    q1  BIGINT NOT NULL CHECK (q1  BETWEEN 1 AND 7),
    q2  BIGINT NOT NULL CHECK (q2  BETWEEN 1 AND 7),
    q3  BIGINT NOT NULL CHECK (q3  BETWEEN 1 AND 7),
    q4  BIGINT NOT NULL CHECK (q4  BETWEEN 1 AND 7),
    q5  BIGINT NOT NULL CHECK (q5  BETWEEN 1 AND 7),
    q6  BIGINT NOT NULL CHECK (q6  BETWEEN 1 AND 7),
    q7  BIGINT NOT NULL CHECK (q7  BETWEEN 1 AND 7),
    q8  BIGINT NOT NULL CHECK (q8  BETWEEN 1 AND 7),
    q9  BIGINT NOT NULL CHECK (q9  BETWEEN 1 AND 7),
    q10 BIGINT NOT NULL CHECK (q10 BETWEEN 1 AND 7),
    q11 BIGINT NOT NULL CHECK (q11 BETWEEN 1 AND 7),
    q12 BIGINT NOT NULL CHECK (q12 BETWEEN 1 AND 7),
    q13 BIGINT NOT NULL CHECK (q13 BETWEEN 1 AND 7),
    q14 BIGINT NOT NULL CHECK (q14 BETWEEN 1 AND 7),
    q15 BIGINT NOT NULL CHECK (q15 BETWEEN 1 AND 7),
    q16 BIGINT NOT NULL CHECK (q16 BETWEEN 1 AND 7),
    q17 BIGINT NOT NULL CHECK (q17 BETWEEN 1 AND 7),
    q18 BIGINT NOT NULL CHECK (q18 BETWEEN 1 AND 7),
    comment      TEXT NOT NULL DEFAULT ''
);

-- Raffle entries can never be joined to participant data: a random id, no
-- session id, no time finer than the day. The whole table is written anew
-- in a random order at each entry (see the store), so the order of the rows
-- says nothing of the order of entry.
CREATE TABLE raffle_entries (
    id         TEXT COLLATE "C" PRIMARY KEY,
    email      TEXT NOT NULL UNIQUE,
    tickets    BIGINT NOT NULL,
    entered_on TEXT NOT NULL
);

-- Every draw, with its seed, so that anyone can repeat it.
CREATE TABLE raffle_draws (
    id        TEXT COLLATE "C" PRIMARY KEY,
    drawn_at  TEXT COLLATE "C" NOT NULL,
    seed      TEXT NOT NULL,
    requested BIGINT NOT NULL,
    entries   BIGINT NOT NULL,
    tickets   BIGINT NOT NULL,
    winners   TEXT NOT NULL
);
