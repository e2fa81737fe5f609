-- The recruitment platform's ids of a session (Prolific, MTurk, another
-- pool), to pay the participant: exported only in the admin's
-- participants.csv, deleted with the session on withdrawal.
CREATE TABLE recruits (
    session_id  TEXT COLLATE "C" PRIMARY KEY REFERENCES sessions (id) ON DELETE CASCADE,
    platform    TEXT COLLATE "C" NOT NULL,
    participant TEXT COLLATE "C" NOT NULL,
    study       TEXT COLLATE "C",
    attempt     TEXT COLLATE "C",
    submit_to   TEXT COLLATE "C"
);

-- One play per platform participant, kept after a withdrawal: a keyed hash
-- of the platform's participant id (the key is in settings), never the id.
CREATE TABLE recruits_seen (
    platform         TEXT COLLATE "C" NOT NULL,
    participant_hash TEXT COLLATE "C" NOT NULL,
    first_seen_at    TEXT COLLATE "C" NOT NULL,
    PRIMARY KEY (platform, participant_hash)
);
