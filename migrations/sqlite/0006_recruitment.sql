-- The recruitment platform's ids of a session (Prolific, MTurk, another
-- pool), to pay the participant: exported only in the admin's
-- participants.csv, deleted with the session on withdrawal.
CREATE TABLE recruits (
    session_id  TEXT PRIMARY KEY REFERENCES sessions (id) ON DELETE CASCADE,
    platform    TEXT NOT NULL,
    participant TEXT NOT NULL,
    study       TEXT,
    attempt     TEXT,
    submit_to   TEXT
);

-- One play per platform participant, kept after a withdrawal: a keyed hash
-- of the platform's participant id (the key is in settings), never the id.
CREATE TABLE recruits_seen (
    platform         TEXT NOT NULL,
    participant_hash TEXT NOT NULL,
    first_seen_at    TEXT NOT NULL,
    PRIMARY KEY (platform, participant_hash)
);
