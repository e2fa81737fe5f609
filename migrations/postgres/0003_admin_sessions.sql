-- The researcher's sign-ins (the admin cookie), as on SQLite: only a hash
-- of the cookie's random id; no IP address, no user agent.
CREATE TABLE admin_sessions (
    id_hash    TEXT COLLATE "C" PRIMARY KEY,
    created_at TEXT COLLATE "C" NOT NULL,
    expires_at TEXT COLLATE "C" NOT NULL
);
CREATE INDEX admin_sessions_by_expiry ON admin_sessions (expires_at);
