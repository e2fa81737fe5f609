-- A session created while the study was a rehearsal says so for good.
ALTER TABLE sessions ADD COLUMN rehearsal BOOLEAN NOT NULL DEFAULT FALSE;
