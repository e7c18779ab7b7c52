-- Users, browser sessions, API tokens and the audit log.
CREATE TABLE users (
    id            INTEGER PRIMARY KEY,
    username      TEXT NOT NULL UNIQUE,
    role          TEXT NOT NULL CHECK (role IN ('annotator', 'lead', 'admin')),
    password_hash TEXT NOT NULL,                -- argon2id
    must_change   INTEGER NOT NULL DEFAULT 0,   -- a one-time password: change it at first login
    disabled      INTEGER NOT NULL DEFAULT 0,
    created_at    TEXT NOT NULL
);

-- A browser session: the cookie holds a random value, the table its sha256 only.
CREATE TABLE sessions (
    id          TEXT PRIMARY KEY,               -- sha256 of the cookie value
    user_id     INTEGER NOT NULL REFERENCES users(id),
    csrf        TEXT NOT NULL,                  -- sent back in X-CSRF-Token on writes
    created_at  TEXT NOT NULL,
    expires_at  REAL NOT NULL                   -- unix seconds
);

-- API tokens for the CLI and the robot bridge (Authorization: Bearer ...), revocable.
CREATE TABLE api_tokens (
    id           INTEGER PRIMARY KEY,
    user_id      INTEGER NOT NULL REFERENCES users(id),
    name         TEXT NOT NULL,
    token_hash   TEXT NOT NULL UNIQUE,          -- sha256 of the token
    created_at   TEXT NOT NULL,
    revoked_at   TEXT,
    last_used_at TEXT
);

-- Who did what: labels, adjudications, training, promotions, downloads, user changes.
CREATE TABLE audit_log (
    id      INTEGER PRIMARY KEY,
    at      TEXT NOT NULL,
    actor   TEXT NOT NULL,
    action  TEXT NOT NULL,
    target  TEXT NOT NULL DEFAULT '',
    detail  TEXT NOT NULL DEFAULT '{}'
);
CREATE INDEX audit_log_at ON audit_log(at);
