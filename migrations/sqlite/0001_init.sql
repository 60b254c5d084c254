-- fracfit's store: uploaded curves, scenes, the job queue with its progress events, API tokens.
-- Times are Unix milliseconds (UTC).

CREATE TABLE experiments (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    name            TEXT    NOT NULL,
    created_at_ms   INTEGER NOT NULL,
    content_hash    TEXT    NOT NULL UNIQUE,      -- sha256 of the upload, hex
    content_type    TEXT    NOT NULL,
    original        BLOB    NOT NULL,             -- the upload, byte for byte
    curve_json      TEXT    NOT NULL,             -- the cleaned curve (cmod_mm, force_n, source)
    summary_json    TEXT    NOT NULL              -- points, peak, final CMOD, units
);

CREATE TABLE scenes (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    created_at_ms   INTEGER NOT NULL,
    content_hash    TEXT    NOT NULL UNIQUE,
    scene_json      TEXT    NOT NULL
);

CREATE TABLE jobs (
    id               INTEGER PRIMARY KEY AUTOINCREMENT,
    kind             TEXT    NOT NULL CHECK (kind IN ('calibration', 'simulation')),
    state            TEXT    NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    attempts         INTEGER NOT NULL DEFAULT 0,   -- runs interrupted by a dead process
    claims           INTEGER NOT NULL DEFAULT 0,   -- times a worker claimed it
    max_attempts     INTEGER NOT NULL DEFAULT 3,
    created_at_ms    INTEGER NOT NULL,
    started_at_ms    INTEGER,
    finished_at_ms   INTEGER,
    heartbeat_at_ms  INTEGER,
    experiment_id    INTEGER REFERENCES experiments (id),
    scene_id         INTEGER REFERENCES scenes (id),
    spec_json        TEXT    NOT NULL,
    progress_json    TEXT,
    result_json      TEXT,
    error            TEXT,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    idempotency_key  TEXT    UNIQUE
);

CREATE INDEX jobs_state ON jobs (state, id);
CREATE INDEX jobs_kind ON jobs (kind, id);

CREATE TABLE job_events (
    id            INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id        INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    at_ms         INTEGER NOT NULL,
    iteration     INTEGER,
    evaluations   INTEGER,
    best_cost     REAL,
    payload_json  TEXT    NOT NULL
);

CREATE INDEX job_events_job ON job_events (job_id, id);

CREATE TABLE api_tokens (
    id            INTEGER PRIMARY KEY AUTOINCREMENT,
    name          TEXT    NOT NULL,
    token_hash    TEXT    NOT NULL UNIQUE,        -- sha256 of the token, hex; the token is never stored
    created_at_ms INTEGER NOT NULL
);
