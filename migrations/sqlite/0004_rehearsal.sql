-- A session created while the study was a rehearsal (simulated participants,
-- event times ahead of the server's clock accepted) says so for good.
ALTER TABLE sessions ADD COLUMN rehearsal INTEGER NOT NULL DEFAULT 0;
