#include "storage/postgres/internal/pg.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "core/base/status_macros.h"

namespace fmpc::internal {
namespace {

std::string Trimmed(const char* message) {
  return std::string(absl::StripTrailingAsciiWhitespace(message == nullptr ? "" : message));
}

// SQLSTATE classes (PostgreSQL manual, appendix A) onto the codes the store promises.
absl::StatusCode CodeOf(std::string_view sqlstate) {
  if (sqlstate == "23505") return absl::StatusCode::kAlreadyExists;  // unique_violation
  // foreign_key_violation: a row whose model went meanwhile (a move recorded while the model
  // is deleted through another replica).
  if (sqlstate == "23503") return absl::StatusCode::kNotFound;
  if (sqlstate == "40001" || sqlstate == "40P01") return absl::StatusCode::kAborted;
  if (sqlstate.substr(0, 2) == "08" || sqlstate == "57P01" || sqlstate == "57P02" ||
      sqlstate == "57P03") {
    return absl::StatusCode::kUnavailable;  // connection lost, server shutting down / starting
  }
  if (sqlstate.substr(0, 2) == "53") return absl::StatusCode::kResourceExhausted;  // disk full...
  if (sqlstate == "57014") return absl::StatusCode::kDeadlineExceeded;  // statement timeout
  return absl::StatusCode::kInternal;
}

}  // namespace

PgParam PgInt(int64_t v) { return PgParam{absl::StrCat(v)}; }

PgParam PgFloat(double v) {
  if (std::isnan(v)) return PgParam{"", true};
  if (std::isinf(v)) return PgParam{v > 0 ? "Infinity" : "-Infinity"};
  // Shortest text that reads back to the same double.
  char buffer[32];
  const std::to_chars_result end = std::to_chars(buffer, buffer + sizeof buffer, v);
  return PgParam{std::string(buffer, end.ptr)};
}

PgParam PgText(std::string_view v) { return PgParam{std::string(v)}; }

PgParam PgBytes(std::string_view v) { return PgParam{std::string(v), false, true}; }

int64_t PgResult::Int(int row, int col) const {
  int64_t v = 0;
  if (!absl::SimpleAtoi(PQgetvalue(result_.get(), row, col), &v)) return 0;
  return v;
}

double PgResult::Float(int row, int col) const {
  if (IsNull(row, col)) return std::nan("");
  return std::strtod(PQgetvalue(result_.get(), row, col), nullptr);
}

std::string PgResult::Text(int row, int col) const {
  return std::string(PQgetvalue(result_.get(), row, col),
                     static_cast<size_t>(PQgetlength(result_.get(), row, col)));
}

std::string PgResult::Bytes(int row, int col) const {
  size_t length = 0;
  unsigned char* raw = PQunescapeBytea(
      reinterpret_cast<const unsigned char*>(PQgetvalue(result_.get(), row, col)), &length);
  if (raw == nullptr) return {};
  std::string out(reinterpret_cast<const char*>(raw), length);
  PQfreemem(raw);
  return out;
}

int64_t PgResult::Affected() const {
  int64_t v = 0;
  (void)absl::SimpleAtoi(PQcmdTuples(result_.get()), &v);
  return v;
}

absl::StatusOr<std::unique_ptr<PgConn>> PgConn::Connect(const std::string& conninfo,
                                                        const std::string& application_name,
                                                        absl::Duration timeout) {
  const std::string seconds = absl::StrCat(std::max<int64_t>(1, absl::ToInt64Seconds(timeout)));
  const char* keys[] = {"dbname", "application_name", "connect_timeout", nullptr};
  const char* values[] = {conninfo.c_str(), application_name.c_str(), seconds.c_str(), nullptr};
  // expand_dbname = 1: the first dbname is the whole connection string, the rest add to it.
  PGconn* conn = PQconnectdbParams(keys, values, 1);
  if (conn == nullptr) return absl::ResourceExhaustedError("postgresql: out of memory");
  if (PQstatus(conn) != CONNECTION_OK) {
    absl::Status s = absl::UnavailableError(
        absl::StrCat("postgresql: cannot connect: ", Trimmed(PQerrorMessage(conn))));
    PQfinish(conn);
    return s;
  }
  auto owned = std::unique_ptr<PgConn>(new PgConn(conn, application_name));
  FMPC_RETURN_IF_ERROR(owned->ConfigureSession());
  return owned;
}

// Generic plans: the store's statements are few, fixed and keyed by the primary key, so a plan
// made once per connection serves every call (partitions are pruned at execution), where
// PostgreSQL's default re-plans each call with its parameters — most of a window read's time.
absl::Status PgConn::ConfigureSession() {
  return Exec("SET plan_cache_mode = force_generic_plan", "postgresql: configure session");
}

PgConn::~PgConn() { PQfinish(conn_); }

absl::Status PgConn::Reconnect() {
  PQreset(conn_);
  prepared_.clear();  // A new session has none of the old one's statements.
  if (ok()) return ConfigureSession();
  return absl::UnavailableError(
      absl::StrCat("postgresql: cannot reconnect: ", Trimmed(PQerrorMessage(conn_))));
}

absl::Status PgConn::StatusOf(const PGresult* result, std::string_view context) {
  const ExecStatusType status = PQresultStatus(result);
  // The server answered (with rows, OK or its own error) unless the connection broke.
  if (ok() || status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK) ++answered_;
  if (status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK) return absl::OkStatus();
  const char* sqlstate = result == nullptr ? nullptr : PQresultErrorField(result, PG_DIAG_SQLSTATE);
  const absl::StatusCode code =
      sqlstate != nullptr ? CodeOf(sqlstate)
                          : (ok() ? absl::StatusCode::kInternal : absl::StatusCode::kUnavailable);
  const char* primary =
      result == nullptr ? nullptr : PQresultErrorField(result, PG_DIAG_MESSAGE_PRIMARY);
  return absl::Status(code, absl::StrCat(std::string(context), ": ",
                                         primary != nullptr ? std::string(primary)
                                                            : Trimmed(PQerrorMessage(conn_))));
}

absl::Status PgConn::Exec(std::string_view sql, std::string_view context) {
  PgResult result(PQexec(conn_, std::string(sql).c_str()));
  return StatusOf(result.get(), context);
}

absl::Status PgConn::Commit(std::string_view context) {
  PgResult result(PQexec(conn_, "COMMIT"));
  if (absl::Status s = StatusOf(result.get(), context); !s.ok()) {
    if (!ok()) {
      return absl::UnavailableError(
          absl::StrCat(std::string(context),
                       ": the connection to PostgreSQL was lost while committing; the "
                       "outcome is unknown (writing the same samples again under the "
                       "REPLACE policy is safe)"));
    }
    return s;
  }
  if (std::string_view(PQcmdStatus(const_cast<PGresult*>(result.get()))) != "COMMIT") {
    return absl::AbortedError(
        absl::StrCat(std::string(context), ": the transaction was rolled back, not committed"));
  }
  return absl::OkStatus();
}

absl::StatusOr<PgResult> PgConn::Query(std::string_view sql, const std::vector<PgParam>& params,
                                       std::string_view context) {
  auto [it, inserted] = prepared_.try_emplace(std::string(sql), "");
  if (inserted) {
    it->second = absl::StrCat("fmpc_", prepared_.size());
    PgResult prepared(PQprepare(conn_, it->second.c_str(), it->first.c_str(),
                                static_cast<int>(params.size()), nullptr));
    if (absl::Status s = StatusOf(prepared.get(), context); !s.ok()) {
      prepared_.erase(it);
      return s;
    }
  }
  std::vector<const char*> values(params.size());
  std::vector<int> lengths(params.size());
  std::vector<int> formats(params.size());
  for (size_t i = 0; i < params.size(); ++i) {
    values[i] = params[i].null ? nullptr : params[i].value.data();
    lengths[i] = static_cast<int>(params[i].value.size());
    formats[i] = params[i].binary ? 1 : 0;
  }
  PgResult result(PQexecPrepared(conn_, it->second.c_str(), static_cast<int>(params.size()),
                                 values.data(), lengths.data(), formats.data(), 0));
  if (absl::Status s = StatusOf(result.get(), context); !s.ok()) return s;
  return result;
}

}  // namespace fmpc::internal
