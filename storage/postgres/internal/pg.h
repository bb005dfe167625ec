// A thin owner of one libpq connection: statements prepared once per connection (keyed by their
// text, which is always a constant of ours — input only ever travels as a parameter), results
// read by column, and PostgreSQL's SQLSTATE mapped onto absl status codes.
//
// Not thread-safe: one connection is used by one thread at a time (PgPool hands them out).
#ifndef FMPC_STORAGE_POSTGRES_INTERNAL_PG_H_
#define FMPC_STORAGE_POSTGRES_INTERNAL_PG_H_

#include <libpq-fe.h>

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace fmpc::internal {

// One statement parameter, sent as text (numbers) or as binary bytes (bytea).
struct PgParam {
  std::string value;
  bool null = false;
  bool binary = false;
};
PgParam PgInt(int64_t v);
PgParam PgFloat(double v);  // NaN is sent as NULL and read back as NaN.
PgParam PgText(std::string_view v);
PgParam PgBytes(std::string_view v);

class PgResult {
 public:
  explicit PgResult(PGresult* result) : result_(result, &PQclear) {}
  int rows() const { return PQntuples(result_.get()); }
  bool IsNull(int row, int col) const { return PQgetisnull(result_.get(), row, col) != 0; }
  int64_t Int(int row, int col) const;
  double Float(int row, int col) const;  // NULL → NaN.
  std::string Text(int row, int col) const;
  std::string Bytes(int row, int col) const;  // bytea, decoded.
  // Rows changed by an INSERT, UPDATE or DELETE.
  int64_t Affected() const;
  const PGresult* get() const { return result_.get(); }

 private:
  std::unique_ptr<PGresult, decltype(&PQclear)> result_;
};

class PgConn {
 public:
  // Connects with `conninfo` (a URI or keyword=value string), naming the session
  // `application_name` (what pg_stat_activity shows, and how a rebuild lock names its holder).
  // UNAVAILABLE with libpq's reason when the server cannot be reached.
  static absl::StatusOr<std::unique_ptr<PgConn>> Connect(const std::string& conninfo,
                                                         const std::string& application_name,
                                                         absl::Duration timeout);
  ~PgConn();
  PgConn(const PgConn&) = delete;
  PgConn& operator=(const PgConn&) = delete;

  // One or more statements without parameters (BEGIN, COMMIT, DDL). `context` starts the message
  // of an error.
  absl::Status Exec(std::string_view sql, std::string_view context);
  // One statement with parameters ($1, $2, ...), prepared at its first use on this connection.
  absl::StatusOr<PgResult> Query(std::string_view sql, const std::vector<PgParam>& params,
                                 std::string_view context);

  // COMMIT, checking that the server committed: a transaction an error had aborted answers
  // COMMIT with ROLLBACK (ABORTED here). A connection lost during COMMIT is UNAVAILABLE with
  // "outcome unknown": the server may have committed before the connection went.
  absl::Status Commit(std::string_view context);

  // Statements this connection has had answered since it was opened; a caller compares two
  // readings to learn whether anything reached the server in between.
  int64_t answered() const { return answered_; }

  // False once the connection is lost (server restart, network); Reconnect tries once.
  bool ok() const { return PQstatus(conn_) == CONNECTION_OK; }
  absl::Status Reconnect();
  const std::string& application_name() const { return application_name_; }

 private:
  PgConn(PGconn* conn, std::string application_name)
      : conn_(conn), application_name_(std::move(application_name)) {}
  // Counts the statement as answered when the server answered it.
  absl::Status StatusOf(const PGresult* result, std::string_view context);
  absl::Status ConfigureSession();

  PGconn* conn_;
  std::string application_name_;
  int64_t answered_ = 0;
  absl::flat_hash_map<std::string, std::string> prepared_;  // SQL text → statement name
};

// Runs `body` in one transaction on `conn`: BEGIN, body, COMMIT (ROLLBACK when body fails).
template <typename Body>
absl::Status InTransaction(PgConn& conn, std::string_view context, Body&& body) {
  if (absl::Status s = conn.Exec("BEGIN", context); !s.ok()) return s;
  absl::Status s = body();
  if (s.ok()) return conn.Commit(context);
  if (conn.ok()) (void)conn.Exec("ROLLBACK", context);
  return s;
}

// Runs `read` (returning absl::StatusOr<T>) in one read-only snapshot: every statement in it
// sees the same committed state.
template <typename T, typename Read>
absl::StatusOr<T> InSnapshot(PgConn& conn, std::string_view context, Read&& read) {
  absl::StatusOr<T> out;
  absl::Status s = InTransaction(conn, context, [&]() -> absl::Status {
    absl::Status level =
        conn.Exec("SET TRANSACTION ISOLATION LEVEL REPEATABLE READ, READ ONLY", context);
    if (!level.ok()) return level;
    out = read();
    return out.status();
  });
  if (!s.ok()) return s;
  return out;
}

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_POSTGRES_INTERNAL_PG_H_
