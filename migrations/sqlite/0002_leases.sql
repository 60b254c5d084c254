-- Leases and attempt history: a running job belongs to the worker whose lease is current;
-- `claims` is the attempt number every worker write is fenced by.

ALTER TABLE jobs ADD COLUMN lease_expires_at_ms INTEGER;
ALTER TABLE jobs ADD COLUMN worker TEXT;

CREATE INDEX jobs_lease ON jobs (state, lease_expires_at_ms);

CREATE TABLE job_attempts (
    job_id         INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    attempt        INTEGER NOT NULL,               -- the job's `claims` when it was claimed
    worker         TEXT    NOT NULL,
    started_at_ms  INTEGER NOT NULL,
    ended_at_ms    INTEGER,
    outcome        TEXT,                           -- succeeded, failed, cancelled, requeued, lease expired
    PRIMARY KEY (job_id, attempt)
);
