-- Which server process made each assignment (on PostgreSQL several serve
-- one study; on SQLite it is always the one).
ALTER TABLE assignments ADD COLUMN decided_by TEXT NOT NULL DEFAULT '';
