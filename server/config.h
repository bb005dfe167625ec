// ServerConfig: everything fmpc-server reads from its TOML file (deploy/fmpc-server.example.toml
// is the annotated reference). Start here when adding an option.
//
// Precedence: built-in defaults < the TOML file < command-line flags (--db, --listen,
// --insecure, --replica-name), applied by the caller before Validate().
//
// The database is either one SQLite file (`db`) or a PostgreSQL database shared by several
// replicas (`[storage] url`); exactly one of them. `--db` takes either (SetDatabase).
//
// Secrets: tokens are held in memory only; nothing in this file logs or prints them.
// ServerConfig::Describe() prints token names and roles, never the tokens, and a database URL
// with its password masked.
//
// Errors: every error names the TOML key ("tokens[2].role: must be one of historian, operator,
// admin, got 'root'") and is INVALID_ARGUMENT (bad content) or NOT_FOUND (file missing).
#ifndef FMPC_SERVER_CONFIG_H_
#define FMPC_SERVER_CONFIG_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/auth.h"

namespace fmpc {

struct TlsConfig {
  std::string cert_path;       // PEM server certificate chain; empty = TLS off
  std::string key_path;        // PEM private key
  std::string client_ca_path;  // optional PEM CA bundle: when set, clients must present a cert
  bool enabled() const { return !cert_path.empty(); }
};

struct QueueConfig {
  // Bounded queues; a full queue answers RESOURCE_EXHAUSTED instead of waiting.
  // Samples waiting for the storage writer (all Ingest streams together); beyond it Ingest
  // answers RESOURCE_EXHAUSTED.
  int ingest_samples = 2000000;
  // OptimizeMove jobs waiting for the solver thread: room for one period's moves of a few
  // hundred loops, so that a short stall of the thread delays moves instead of refusing them
  // (each job is a small request; its deadline still ends it).
  int solves = 256;
  int rebuilds = 4;   // pending RebuildRuleSet jobs (one runs at a time)
  int storage = 256;  // pending storage reads / model calls (Query, ListTags, Models.*)
};

struct StorageConfig {
  // PostgreSQL (storage/postgres/pg_store.h): "postgresql://user:password@host:port/db?...",
  // "postgres://..." or libpq's "host=... dbname=..."; "" = the SQLite file `db`. The keys
  // below up to refresh_ms apply to PostgreSQL only.
  std::string url;
  int connections = 4;      // pooled connections for reads and model changes, [1, 64]
  int partition_days = 30;  // width of one sample partition, days, [1, 3660]
  int retention_days = 0;   // drop sample partitions older than this, days, >= 0 (0 = keep all)
  // How often this replica reads the model list for other replicas' changes (new, rebuilt,
  // activated, rolled back or deleted models), ms, [50, 60000].
  int refresh_ms = 200;

  // The keys below apply to the SQLite file only.
  // PRAGMA synchronous: "full" (default; an acknowledged sample survives power loss) or
  // "normal" (survives kill -9 only). storage/sqlite_store.h.
  std::string synchronous = "full";
  int wal_autocheckpoint_pages = 4000;  // PRAGMA wal_autocheckpoint, pages, [0, 1e7]; 0 = off
  int busy_timeout_ms = 5000;           // wait for a lock held by another process, [0, 600000]
  // Cap on the database file, bytes (0 = none, else >= 65536): writes beyond it fail with
  // RESOURCE_EXHAUSTED as a full disk would.
  std::int64_t max_database_bytes = 0;
  // The in-memory tail of each read tag's newest samples (storage/sqlite_store.h): points per
  // tag [0, 1e6] (0 = off) and tags [0, 1e6]; about 24 bytes per point.
  int tail_points_per_tag = 512;
  int tail_max_tags = 4096;
};

// "<hostname>:<pid>", the hostname cut so that the whole fits in 63 bytes.
std::string DefaultReplicaName();

struct ServerConfig {
  std::string listen = "127.0.0.1:50051";  // host:port, [v6]:port, or unix:/path
  // The HTTP port (GET /metrics): host:port, "" = off. Plain HTTP without tokens, so beyond
  // loopback only with `insecure`.
  std::string http_listen;
  std::string db_path;    // SQLite file (created if missing); "" when storage.url is set
  bool insecure = false;  // allow a non-loopback listener without TLS and tokens
  TlsConfig tls;
  QueueConfig queues;
  StorageConfig storage;
  std::vector<TokenEntry> tokens;  // empty = authentication off (loopback/insecure only)
  std::int64_t max_receive_message_bytes = 16 * 1024 * 1024;  // bytes, per message
  int max_horizon = 200;                                      // Predict/OptimizeMove: steps
  // [audit] moves_per_model: recorded OptimizeMove answers kept per model, [1, 10,000,000]
  // (ListMoves; the oldest go first).
  std::int64_t audit_moves_per_model = 10'000;
  std::string log_level = "info";  // trace, debug, info, warn, error
  // This server's name among the replicas on one database: a refused rebuild names the replica
  // that holds the model. 1..63 bytes of [A-Za-z0-9_.:-]; default "<hostname>:<pid>".
  std::string replica_name = DefaultReplicaName();

  bool uses_postgres() const { return !storage.url.empty(); }
  // Checks every field and the listen policy (server/listen_policy.h). Errors name the key.
  absl::Status Validate() const;
  // One line, key=value, safe to log (token names and roles only).
  std::string Describe() const;
};

// True for a PostgreSQL connection: a URI ("postgresql://…" or "postgres://…") or libpq's
// keyword=value form ("host=db1 dbname=fmpc"). A SQLite path that begins with "word=" must be
// written as "./word=…".
bool IsPostgresConnection(absl::string_view db);

// `db_or_connection` (the --db flag) as the database: a PostgreSQL connection sets storage.url,
// anything else the SQLite path; the other one is cleared, so the flag overrides the file's.
void SetDatabase(const std::string& db_or_connection, ServerConfig* config);

// The connection string with its password (the URI's user info or password= parameter, or the
// password keyword) replaced by "***", for logs and error messages:
// "postgresql://fmpc:***@db1/fmpc", "host=db1 password=***".
std::string MaskedConnection(absl::string_view connection);

// Parses TOML text. `source` names the file in error messages. Unknown keys are errors (a typo
// must not silently fall back to a default). Does not call Validate().
absl::StatusOr<ServerConfig> ParseServerConfig(absl::string_view toml_text,
                                               absl::string_view source = "config");
// Reads and parses a file; token_file entries are resolved relative to the process cwd.
absl::StatusOr<ServerConfig> LoadServerConfig(const std::string& path);

}  // namespace fmpc

#endif  // FMPC_SERVER_CONFIG_H_
