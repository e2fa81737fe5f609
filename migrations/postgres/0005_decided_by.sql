-- Which server process made each assignment (several serve one study).
ALTER TABLE assignments ADD COLUMN decided_by TEXT NOT NULL DEFAULT '';
