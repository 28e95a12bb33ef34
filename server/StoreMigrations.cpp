#include "server/StoreMigrations.h"

#include <stdexcept>

namespace nbflip::server {

const std::vector<Migration>& sqliteMigrations() {
  static const std::vector<Migration> migrations = {
      {1, R"(CREATE TABLE IF NOT EXISTS jobs (
            id TEXT PRIMARY KEY,
            name TEXT NOT NULL,
            status TEXT NOT NULL,
            scene TEXT NOT NULL,
            meshes TEXT NOT NULL,
            queue_pos INTEGER NOT NULL,
            created_at REAL NOT NULL,
            started_at REAL,
            finished_at REAL,
            frame INTEGER NOT NULL DEFAULT -1,
            frames INTEGER NOT NULL,
            sim_time REAL NOT NULL DEFAULT 0,
            duration REAL NOT NULL,
            eta REAL,
            error TEXT,
            cancel_requested INTEGER NOT NULL DEFAULT 0,
            deleted INTEGER NOT NULL DEFAULT 0,
            attempts INTEGER NOT NULL DEFAULT 0,
            interruptions INTEGER NOT NULL DEFAULT 0,
            idem_key TEXT UNIQUE,
            body_hash TEXT);
          CREATE INDEX IF NOT EXISTS jobs_queue ON jobs(status, queue_pos);
          CREATE TABLE IF NOT EXISTS events (
            job_id TEXT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
            seq INTEGER NOT NULL,
            type TEXT NOT NULL,
            frame INTEGER,
            data TEXT NOT NULL,
            PRIMARY KEY (job_id, seq)) WITHOUT ROWID;
          -- A frame re-run after a hard kill (resumed from an older checkpoint) is announced once.
          CREATE UNIQUE INDEX IF NOT EXISTS events_frame ON events(job_id, frame)
            WHERE type = 'frame';)"},
      // The node that runs or ran the job (DESIGN section 7).
      {2, "ALTER TABLE jobs ADD COLUMN node TEXT"},
  };
  return migrations;
}

const std::vector<Migration>& postgresMigrations() {
  static const std::vector<Migration> migrations = {
      {1, R"(CREATE TABLE jobs (
            id text PRIMARY KEY,
            -- Submission order for listings (queue_pos changes when a job is requeued).
            ord bigint GENERATED ALWAYS AS IDENTITY,
            name text NOT NULL,
            status text NOT NULL,
            scene text NOT NULL,
            meshes text NOT NULL,
            queue_pos bigint NOT NULL,
            created_at double precision NOT NULL,
            started_at double precision,
            finished_at double precision,
            frame integer NOT NULL DEFAULT -1,
            frames integer NOT NULL,
            sim_time double precision NOT NULL DEFAULT 0,
            duration double precision NOT NULL,
            eta double precision,
            error text,
            cancel_requested boolean NOT NULL DEFAULT false,
            deleted boolean NOT NULL DEFAULT false,
            attempts integer NOT NULL DEFAULT 0,
            interruptions integer NOT NULL DEFAULT 0,
            idem_key text UNIQUE,
            body_hash text,
            node text,
            -- Database clock (seconds since the epoch), so the nodes' clocks need not agree.
            lease_expires_at double precision,
            -- The job's last event seq: taken under the row lock, so seqs have no gaps and
            -- commit in order.
            last_seq bigint NOT NULL DEFAULT 0);
          CREATE SEQUENCE job_queue_pos;
          CREATE INDEX jobs_queued ON jobs (queue_pos) WHERE status = 'queued' AND NOT deleted;
          CREATE INDEX jobs_running ON jobs (lease_expires_at) WHERE status = 'running';
          CREATE TABLE events (
            job_id text NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
            seq bigint NOT NULL,
            type text NOT NULL,
            frame integer,
            data text NOT NULL,
            PRIMARY KEY (job_id, seq));
          CREATE UNIQUE INDEX events_frame ON events (job_id, frame) WHERE type = 'frame';)"},
  };
  return migrations;
}

std::vector<Migration> pendingMigrations(const std::vector<Migration>& all, int current,
                                         const std::string& store) {
  const int newest = all.empty() ? 0 : all.back().version;
  if (current > newest)
    throw std::runtime_error(store + ": the database has schema version " +
                             std::to_string(current) + ", newer than this nbflipd knows (" +
                             std::to_string(newest) + "); run a newer nbflipd");
  std::vector<Migration> pending;
  for (const Migration& m : all)
    if (m.version > current) pending.push_back(m);
  return pending;
}

}  // namespace nbflip::server
