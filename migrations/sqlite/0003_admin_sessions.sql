-- The researcher's sign-ins (the admin cookie). Only a hash of the cookie's
-- random id is kept, bound to the admin token it was signed in with, so a
-- new admin token matches none of them; no IP address, no user agent.
-- Signing out deletes the row; expired rows are deleted at start and at
-- every sign-in.
CREATE TABLE admin_sessions (
    id_hash    TEXT PRIMARY KEY,
    created_at TEXT NOT NULL,
    expires_at TEXT NOT NULL
);
CREATE INDEX admin_sessions_by_expiry ON admin_sessions (expires_at);
