#pragma once
// Every schema change of both job stores, in one place and in order. Each store keeps the
// version it reached in a one-row table schema_version and, when it opens, applies the
// migrations after it in one transaction (a shared store under an advisory lock, so daemons
// starting together migrate once). A database newer than this build is refused, not guessed at.
#include <string>
#include <vector>

namespace nbflip::server {

struct Migration {
  int version;
  const char* sql;  ///< one or more statements
};

/// SQLite (SqliteJobStore). Version 1 is the schema from before versioning, written so that it
/// adopts such a database unchanged.
const std::vector<Migration>& sqliteMigrations();
/// PostgreSQL (PgJobStore).
const std::vector<Migration>& postgresMigrations();

/// The migrations after `current`, oldest first. Throws std::runtime_error naming `store` when
/// the database is newer than every migration known here.
std::vector<Migration> pendingMigrations(const std::vector<Migration>& all, int current,
                                         const std::string& store);

/// The jobs columns a JobRecord is read from, in its field order (both stores name them alike).
inline constexpr const char* kJobColumns =
    "id, name, status, scene, meshes, created_at, started_at, finished_at, frame, frames, "
    "sim_time, duration, eta, error, cancel_requested, attempts, node";

inline constexpr const char* kSchemaVersionTable =
    "CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)";

}  // namespace nbflip::server
