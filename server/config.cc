#include "server/config.h"

#include <sys/stat.h>
#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <string_view>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/base/status_macros.h"
#include "server/listen_policy.h"
#include "storage/postgres/pg_store.h"
#include "storage/rebuild_locks.h"

namespace fmpc {
namespace {

absl::Status RejectUnknownKeys(const toml::table& table, const std::set<std::string>& known,
                               absl::string_view prefix) {
  for (const auto& [key, node] : table) {
    if (known.count(std::string(key.str())) == 0) {
      return absl::InvalidArgumentError(absl::StrCat(prefix, std::string(key.str()),
                                                     ": unknown key (expected one of ",
                                                     absl::StrJoin(known, ", "), ")"));
    }
  }
  return absl::OkStatus();
}

absl::Status ReadString(const toml::table& table, const char* key, absl::string_view prefix,
                        std::string* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) return absl::OkStatus();
  const auto value = node->value<std::string>();
  if (!node->is_string() || !value) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, key, ": must be a string"));
  }
  *out = *value;
  return absl::OkStatus();
}

absl::Status ReadBool(const toml::table& table, const char* key, absl::string_view prefix,
                      bool* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) return absl::OkStatus();
  if (!node->is_boolean()) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, key, ": must be true or false"));
  }
  *out = *node->value<bool>();
  return absl::OkStatus();
}

template <typename Int>
absl::Status ReadInt(const toml::table& table, const char* key, absl::string_view prefix,
                     Int* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) return absl::OkStatus();
  if (!node->is_integer()) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, key, ": must be an integer"));
  }
  *out = static_cast<Int>(*node->value<std::int64_t>());
  return absl::OkStatus();
}

absl::StatusOr<const toml::table*> SubTable(const toml::table& root, const char* key) {
  const toml::node* node = root.get(key);
  if (node == nullptr) return nullptr;
  if (!node->is_table()) {
    return absl::InvalidArgumentError(absl::StrCat(key, ": must be a table ([", key, "])"));
  }
  return node->as_table();
}

absl::StatusOr<std::string> ReadSecretFile(const std::string& path, absl::string_view field) {
  // As ssh does with private keys: a secret that group or others may read (or replace) is
  // already shared, so the server refuses to start rather than trust it.
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && (st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    return absl::PermissionDeniedError(absl::StrCat(
        field, ": '", path, "' has mode ", mode,
        "; a token file must be readable by its owner only (mode 0600 or 0400: chmod 600 '", path,
        "')"));
  }
  std::ifstream in(path);
  if (!in) {
    return absl::NotFoundError(absl::StrCat(field, ": cannot read '", path, "'"));
  }
  std::stringstream buffer;
  buffer << in.rdbuf();
  return std::string(absl::StripAsciiWhitespace(buffer.str()));
}

absl::Status ParseTokens(const toml::table& root, ServerConfig* config) {
  const toml::node* node = root.get("tokens");
  if (node == nullptr) return absl::OkStatus();
  const toml::array* array = node->as_array();
  if (array == nullptr) {
    return absl::InvalidArgumentError("tokens: must be an array of tables ([[tokens]])");
  }
  for (std::size_t i = 0; i < array->size(); ++i) {
    const std::string prefix = absl::StrCat("tokens[", i, "].");
    const toml::node& element = (*array)[i];
    const toml::table* entry = element.as_table();
    if (entry == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("tokens[", i, "]: must be a table"));
    }
    FMPC_RETURN_IF_ERROR(
        RejectUnknownKeys(*entry, {"name", "token", "token_file", "role"}, prefix));
    TokenEntry token;
    std::string role = "";
    std::string token_file;
    FMPC_RETURN_IF_ERROR(ReadString(*entry, "name", prefix, &token.name));
    FMPC_RETURN_IF_ERROR(ReadString(*entry, "token", prefix, &token.token));
    FMPC_RETURN_IF_ERROR(ReadString(*entry, "token_file", prefix, &token_file));
    FMPC_RETURN_IF_ERROR(ReadString(*entry, "role", prefix, &role));
    if (!token_file.empty()) {
      if (!token.token.empty()) {
        return absl::InvalidArgumentError(
            absl::StrCat(prefix, "token_file: give either token or token_file, not both"));
      }
      FMPC_ASSIGN_OR_RETURN(token.token,
                            ReadSecretFile(token_file, absl::StrCat(prefix, "token_file")));
    }
    absl::StatusOr<Role> parsed = ParseRole(role);
    if (!parsed.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(prefix, parsed.status().message()));
    }
    token.role = *parsed;
    config->tokens.push_back(std::move(token));
  }
  return absl::OkStatus();
}

constexpr char kBothDatabases[] =
    "storage.url: give either db (a SQLite file) or storage.url (PostgreSQL), not both";

absl::Status ParseStorage(const toml::table& storage, ServerConfig* config) {
  FMPC_RETURN_IF_ERROR(
      RejectUnknownKeys(storage,
                        {"url", "connections", "partition_days", "retention_days", "refresh_ms",
                         "synchronous", "wal_autocheckpoint_pages", "busy_timeout_ms",
                         "max_database_bytes", "tail_points_per_tag", "tail_max_tags"},
                        "storage."));
  StorageConfig& out = config->storage;
  FMPC_RETURN_IF_ERROR(ReadString(storage, "url", "storage.", &out.url));
  FMPC_RETURN_IF_ERROR(ReadInt(storage, "connections", "storage.", &out.connections));
  FMPC_RETURN_IF_ERROR(ReadInt(storage, "partition_days", "storage.", &out.partition_days));
  FMPC_RETURN_IF_ERROR(ReadInt(storage, "retention_days", "storage.", &out.retention_days));
  FMPC_RETURN_IF_ERROR(ReadInt(storage, "refresh_ms", "storage.", &out.refresh_ms));
  FMPC_RETURN_IF_ERROR(ReadString(storage, "synchronous", "storage.", &out.synchronous));
  FMPC_RETURN_IF_ERROR(
      ReadInt(storage, "wal_autocheckpoint_pages", "storage.", &out.wal_autocheckpoint_pages));
  FMPC_RETURN_IF_ERROR(ReadInt(storage, "busy_timeout_ms", "storage.", &out.busy_timeout_ms));
  FMPC_RETURN_IF_ERROR(ReadInt(storage, "max_database_bytes", "storage.", &out.max_database_bytes));
  FMPC_RETURN_IF_ERROR(
      ReadInt(storage, "tail_points_per_tag", "storage.", &out.tail_points_per_tag));
  return ReadInt(storage, "tail_max_tags", "storage.", &out.tail_max_tags);
}

absl::Status ParseTable(const toml::table& root, ServerConfig* config) {
  FMPC_RETURN_IF_ERROR(RejectUnknownKeys(
      root,
      {"listen", "http_listen", "db", "insecure", "max_receive_message_bytes", "max_horizon",
       "log_level", "replica_name", "tls", "queues", "storage", "audit", "tokens"},
      ""));
  FMPC_RETURN_IF_ERROR(ReadString(root, "listen", "", &config->listen));
  FMPC_RETURN_IF_ERROR(ReadString(root, "http_listen", "", &config->http_listen));
  FMPC_RETURN_IF_ERROR(ReadString(root, "db", "", &config->db_path));
  FMPC_RETURN_IF_ERROR(ReadBool(root, "insecure", "", &config->insecure));
  FMPC_RETURN_IF_ERROR(
      ReadInt(root, "max_receive_message_bytes", "", &config->max_receive_message_bytes));
  FMPC_RETURN_IF_ERROR(ReadInt(root, "max_horizon", "", &config->max_horizon));
  FMPC_RETURN_IF_ERROR(ReadString(root, "log_level", "", &config->log_level));
  FMPC_RETURN_IF_ERROR(ReadString(root, "replica_name", "", &config->replica_name));

  FMPC_ASSIGN_OR_RETURN(const toml::table* tls, SubTable(root, "tls"));
  if (tls != nullptr) {
    FMPC_RETURN_IF_ERROR(RejectUnknownKeys(*tls, {"cert", "key", "client_ca"}, "tls."));
    FMPC_RETURN_IF_ERROR(ReadString(*tls, "cert", "tls.", &config->tls.cert_path));
    FMPC_RETURN_IF_ERROR(ReadString(*tls, "key", "tls.", &config->tls.key_path));
    FMPC_RETURN_IF_ERROR(ReadString(*tls, "client_ca", "tls.", &config->tls.client_ca_path));
  }
  FMPC_ASSIGN_OR_RETURN(const toml::table* queues, SubTable(root, "queues"));
  if (queues != nullptr) {
    FMPC_RETURN_IF_ERROR(
        RejectUnknownKeys(*queues, {"ingest_samples", "solves", "rebuilds", "storage"}, "queues."));
    FMPC_RETURN_IF_ERROR(
        ReadInt(*queues, "ingest_samples", "queues.", &config->queues.ingest_samples));
    FMPC_RETURN_IF_ERROR(ReadInt(*queues, "solves", "queues.", &config->queues.solves));
    FMPC_RETURN_IF_ERROR(ReadInt(*queues, "rebuilds", "queues.", &config->queues.rebuilds));
    FMPC_RETURN_IF_ERROR(ReadInt(*queues, "storage", "queues.", &config->queues.storage));
  }
  FMPC_ASSIGN_OR_RETURN(const toml::table* storage, SubTable(root, "storage"));
  if (storage != nullptr) FMPC_RETURN_IF_ERROR(ParseStorage(*storage, config));
  if (root.get("db") != nullptr && !config->storage.url.empty()) {
    return absl::InvalidArgumentError(kBothDatabases);
  }
  FMPC_ASSIGN_OR_RETURN(const toml::table* audit, SubTable(root, "audit"));
  if (audit != nullptr) {
    FMPC_RETURN_IF_ERROR(RejectUnknownKeys(*audit, {"moves_per_model"}, "audit."));
    FMPC_RETURN_IF_ERROR(
        ReadInt(*audit, "moves_per_model", "audit.", &config->audit_moves_per_model));
  }
  return ParseTokens(root, config);
}

absl::Status CheckRange(absl::string_view key, std::int64_t value, std::int64_t lo,
                        std::int64_t hi) {
  if (value < lo || value > hi) {
    return absl::InvalidArgumentError(
        absl::StrCat(key, ": must be in [", lo, ", ", hi, "], got ", value));
  }
  return absl::OkStatus();
}

bool IsPostgresUri(absl::string_view db) {
  return absl::StartsWith(db, "postgresql://") || absl::StartsWith(db, "postgres://");
}

bool IsKeywordByte(char c) {
  return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '_';
}

// libpq's keyword=value form ("host=db1 dbname=fmpc"): it begins with a keyword and '='.
bool IsKeywordConnection(absl::string_view db) {
  db = absl::StripLeadingAsciiWhitespace(db);
  std::size_t i = 0;
  while (i < db.size() && IsKeywordByte(db[i])) ++i;
  if (i == 0) return false;
  while (i < db.size() && db[i] == ' ') ++i;
  return i < db.size() && db[i] == '=';
}

// The keyword=value string with the value of `password` (quoted or not) replaced by ***.
std::string MaskedKeywordPassword(absl::string_view connection) {
  const std::string_view text(connection.data(), connection.size());
  std::string out;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && text[i] == ' ') out.push_back(text[i++]);
    const std::size_t key_start = i;
    while (i < text.size() && IsKeywordByte(text[i])) ++i;
    const std::string_view key = text.substr(key_start, i - key_start);
    while (i < text.size() && text[i] != '=' && !IsKeywordByte(text[i])) ++i;
    if (i < text.size() && text[i] == '=') ++i;
    while (i < text.size() && text[i] == ' ') ++i;
    out.append(text.substr(key_start, i - key_start));
    // The value: '...' with backslash escapes, or up to the next blank.
    const std::size_t value_start = i;
    if (i < text.size() && text[i] == '\'') {
      for (++i; i < text.size() && text[i] != '\''; ++i) {
        if (text[i] == '\\') ++i;
      }
      if (i < text.size()) ++i;
    } else {
      while (i < text.size() && text[i] != ' ') ++i;
    }
    out.append(key == "password" ? "***" : text.substr(value_start, i - value_start));
    const std::size_t blanks = i;
    while (i < text.size() && text[i] == ' ') ++i;
    out.append(text.substr(blanks, i - blanks));
  }
  return out;
}

// Exactly one database, and the keys of the one chosen.
absl::Status ValidateDatabase(const ServerConfig& config) {
  const StorageConfig& storage = config.storage;
  if (config.db_path.empty() && storage.url.empty()) {
    return absl::InvalidArgumentError(
        "db: must name the SQLite file or a PostgreSQL URL (--db, db = \"...\" or [storage] "
        "url = \"postgresql://...\")");
  }
  if (!config.db_path.empty() && !storage.url.empty()) {
    return absl::InvalidArgumentError(kBothDatabases);
  }
  if (IsPostgresConnection(config.db_path)) {
    return absl::InvalidArgumentError(
        "db: names the SQLite file; a PostgreSQL URL goes in [storage] url (or --db)");
  }
  if (!storage.url.empty() && !IsPostgresConnection(storage.url)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "storage.url: must be a postgresql:// (or postgres://) URL or a libpq keyword=value "
        "string, got '",
        MaskedConnection(storage.url), "'"));
  }
  FMPC_RETURN_IF_ERROR(CheckRange("storage.connections", storage.connections, 1, 64));
  FMPC_RETURN_IF_ERROR(CheckRange("storage.partition_days", storage.partition_days, 1, 3660));
  if (storage.retention_days < 0 || storage.retention_days > kMaxRetentionDays) {
    return absl::InvalidArgumentError(
        absl::StrCat("storage.retention_days: must be in [0, ", kMaxRetentionDays,
                     "] (0 keeps every sample), got ", storage.retention_days));
  }
  FMPC_RETURN_IF_ERROR(CheckRange("storage.refresh_ms", storage.refresh_ms, 50, 60'000));
  return ValidateReplicaName(config.replica_name);
}

}  // namespace

absl::StatusOr<ServerConfig> ParseServerConfig(absl::string_view toml_text,
                                               absl::string_view source) {
  ServerConfig config;
  toml::table root;
  try {
    root = toml::parse(std::string_view(toml_text.data(), toml_text.size()),
                       std::string_view(source.data(), source.size()));
  } catch (const toml::parse_error& error) {
    const auto& begin = error.source().begin;
    return absl::InvalidArgumentError(absl::StrCat(source, ":", begin.line, ":", begin.column, ": ",
                                                   std::string(error.description())));
  }
  FMPC_RETURN_IF_ERROR(ParseTable(root, &config));
  return config;
}

absl::StatusOr<ServerConfig> LoadServerConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("--config: cannot read '", path, "'"));
  std::stringstream buffer;
  buffer << in.rdbuf();
  return ParseServerConfig(buffer.str(), path);
}

std::string DefaultReplicaName() {
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0 || host[0] == '\0') {
    std::snprintf(host, sizeof host, "fmpc-server");
  }
  const std::string pid = absl::StrCat(":", ::getpid());
  std::string name(host);
  // Only the allowed bytes: a hostname is [A-Za-z0-9.-] already, but nothing enforces it.
  for (char& c : name) {
    if (!IsReplicaNameByte(c)) c = '-';
  }
  name.resize(std::min(name.size(), kMaxReplicaNameBytes - pid.size()));
  return name + pid;
}

bool IsPostgresConnection(absl::string_view db) {
  return IsPostgresUri(db) || IsKeywordConnection(db);
}

void SetDatabase(const std::string& db_or_connection, ServerConfig* config) {
  if (IsPostgresConnection(db_or_connection)) {
    config->storage.url = db_or_connection;
    config->db_path.clear();
  } else {
    config->db_path = db_or_connection;
    config->storage.url.clear();
  }
}

std::string MaskedConnection(absl::string_view connection) {
  // Any scheme is masked as a URI: a refused one is echoed in an error message.
  if (connection.find("://") == absl::string_view::npos) {
    return MaskedKeywordPassword(connection);
  }
  std::string out(connection);
  const std::size_t start = out.find("://") + 3;
  const std::size_t end = std::min(out.find_first_of("/?", start), out.size());
  const std::size_t at = out.rfind('@', end);
  if (at != std::string::npos && at >= start) {
    const std::size_t colon = out.find(':', start);
    if (colon < at) out.replace(colon + 1, at - colon - 1, "***");
  }
  // A password= parameter in the query, up to the next '&'.
  const std::size_t query = out.find('?');
  for (std::size_t p = query; p != std::string::npos && p < out.size(); p = out.find('&', p + 1)) {
    constexpr absl::string_view kKey = "password=";
    if (absl::string_view(out).substr(p + 1, kKey.size()) != kKey) continue;
    const std::size_t value = p + 1 + kKey.size();
    const std::size_t value_end = std::min(out.find('&', value), out.size());
    out.replace(value, value_end - value, "***");
  }
  return out;
}

absl::Status ServerConfig::Validate() const {
  FMPC_RETURN_IF_ERROR(ValidateDatabase(*this));
  FMPC_RETURN_IF_ERROR(ParseListenAddress(listen).status());
  if (!http_listen.empty()) {
    FMPC_ASSIGN_OR_RETURN(const ListenAddress http, ParseListenAddress(http_listen, "http_listen"));
    if (http.is_unix) {
      return absl::InvalidArgumentError("http_listen: must be host:port, not a unix socket");
    }
    if (!IsLoopback(http) && !insecure) {
      return absl::FailedPreconditionError(absl::StrCat(
          "http_listen: '", http_listen,
          "' is reachable beyond this host and the HTTP port has neither TLS nor tokens; listen "
          "on loopback (a scraper on this host, or a proxy) or pass --insecure"));
    }
  }
  FMPC_RETURN_IF_ERROR(CheckRange("max_receive_message_bytes", max_receive_message_bytes, 4096,
                                  std::int64_t{1} << 30));
  FMPC_RETURN_IF_ERROR(CheckRange("max_horizon", max_horizon, 1, 10000));
  FMPC_RETURN_IF_ERROR(CheckRange("queues.ingest_samples", queues.ingest_samples, 1000, 1 << 30));
  FMPC_RETURN_IF_ERROR(CheckRange("queues.solves", queues.solves, 1, 1 << 20));
  FMPC_RETURN_IF_ERROR(CheckRange("queues.rebuilds", queues.rebuilds, 1, 1024));
  FMPC_RETURN_IF_ERROR(CheckRange("queues.storage", queues.storage, 1, 1 << 20));
  if (storage.synchronous != "full" && storage.synchronous != "normal") {
    return absl::InvalidArgumentError(absl::StrCat(
        "storage.synchronous: must be full or normal, got '", storage.synchronous, "'"));
  }
  FMPC_RETURN_IF_ERROR(CheckRange("storage.wal_autocheckpoint_pages",
                                  storage.wal_autocheckpoint_pages, 0, 10'000'000));
  FMPC_RETURN_IF_ERROR(CheckRange("storage.busy_timeout_ms", storage.busy_timeout_ms, 0, 600'000));
  FMPC_RETURN_IF_ERROR(
      CheckRange("storage.tail_points_per_tag", storage.tail_points_per_tag, 0, 1'000'000));
  FMPC_RETURN_IF_ERROR(CheckRange("storage.tail_max_tags", storage.tail_max_tags, 0, 1'000'000));
  if (storage.max_database_bytes != 0) {
    FMPC_RETURN_IF_ERROR(CheckRange("storage.max_database_bytes", storage.max_database_bytes, 65536,
                                    std::int64_t{1} << 50));
  }
  FMPC_RETURN_IF_ERROR(CheckRange("audit.moves_per_model", audit_moves_per_model, 1, 10'000'000));
  static const std::set<std::string> kLevels = {"trace", "debug", "info", "warn", "error"};
  if (kLevels.count(log_level) == 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "log_level: must be one of trace, debug, info, warn, error, got '", log_level, "'"));
  }
  if (tls.enabled() != !tls.key_path.empty()) {
    return absl::InvalidArgumentError(tls.enabled() ? "tls.key: required when tls.cert is set"
                                                    : "tls.cert: required when tls.key is set");
  }
  if (!tls.client_ca_path.empty() && !tls.enabled()) {
    return absl::InvalidArgumentError("tls.client_ca: needs tls.cert and tls.key");
  }
  std::set<std::string> names;
  for (std::size_t i = 0; i < tokens.size(); ++i) {
    const std::string prefix = absl::StrCat("tokens[", i, "].");
    if (tokens[i].name.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(prefix, "name: must not be empty"));
    }
    if (!names.insert(tokens[i].name).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, "name: duplicate token name '", tokens[i].name, "'"));
    }
    if (tokens[i].token.size() < 16) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, "token: must be at least 16 characters"));
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (ConstantTimeEquals(tokens[i].token, tokens[j].token)) {
        return absl::InvalidArgumentError(
            absl::StrCat(prefix, "token: same secret as tokens[", j, "]"));
      }
    }
  }
  return CheckListenPolicy(listen, tls.enabled(), !tokens.empty(), insecure);
}

std::string ServerConfig::Describe() const {
  std::vector<std::string> token_names;
  token_names.reserve(tokens.size());
  for (const TokenEntry& t : tokens) {
    token_names.push_back(absl::StrCat(t.name, ":", RoleName(t.role)));
  }
  return absl::StrCat(
      "listen=", listen, " http_listen=", http_listen.empty() ? "off" : http_listen,
      " db=", uses_postgres() ? MaskedConnection(storage.url) : db_path,
      " replica_name=", replica_name, " tls=", tls.enabled() ? "on" : "off",
      " insecure=", insecure ? "true" : "false", " tokens=[", absl::StrJoin(token_names, ","),
      "] max_receive_message_bytes=", max_receive_message_bytes,
      " queue_ingest=", queues.ingest_samples, " queue_solves=", queues.solves,
      " queue_rebuilds=", queues.rebuilds, " queue_storage=", queues.storage,
      " synchronous=", storage.synchronous,
      " wal_autocheckpoint_pages=", storage.wal_autocheckpoint_pages,
      " tail_points_per_tag=", storage.tail_points_per_tag, " connections=", storage.connections,
      " refresh_ms=", storage.refresh_ms, " audit_moves_per_model=", audit_moves_per_model);
}

}  // namespace fmpc
