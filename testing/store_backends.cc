#include "testing/store_backends.h"

#include "storage/postgres/pg_store.h"
#include "storage/sqlite_store.h"

namespace fmpc::testing {

std::optional<std::string> NewStoreLocation(const std::string& backend, const TempDir& dir,
                                            const std::string& file) {
  if (backend == "postgresql") return FreshPostgresDatabase();
  return dir.File(file);
}

absl::StatusOr<std::unique_ptr<Store>> OpenStore(const std::string& backend,
                                                 const std::string& where) {
  if (backend == "postgresql") {
    PgStoreOptions options;
    options.url = where;
    options.replica_name = "test";
    absl::StatusOr<std::unique_ptr<PgStore>> store = PgStore::Open(options);
    if (!store.ok()) return store.status();
    return std::unique_ptr<Store>(*std::move(store));
  }
  SqliteStoreOptions options;
  options.path = where;
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(options);
  if (!store.ok()) return store.status();
  return std::unique_ptr<Store>(*std::move(store));
}

bool StoreFixture::OpenNewStore(const std::string& file) {
  std::optional<std::string> where = NewStoreLocation(Backend(), dir_, file);
  if (!where) return false;
  where_ = *where;
  Reopen();
  return true;
}

SqliteStoreOptions StoreFixture::FileOptions() const {
  SqliteStoreOptions options;
  options.path = where_;
  return options;
}

void StoreFixture::Reopen() {
  store_.reset();
  absl::StatusOr<std::unique_ptr<Store>> store = OpenStore(Backend(), where_);
  ASSERT_TRUE(store.ok()) << store.status();
  store_ = *std::move(store);
}

}  // namespace fmpc::testing
