// The stores a storage test runs against, by name: "sqlite" (a file) and "postgresql" (a database
// on the test cluster, testing/postgres.h). A suite parameterized over kStoreBackends runs each
// test on both; on a machine without the cluster the PostgreSQL half skips, saying so.
//
//   void SetUp() override {
//     std::optional<std::string> where = testing::NewStoreLocation(GetParam(), dir_, "t.db");
//     if (!where) GTEST_SKIP() << testing::kNoPostgres;
//     store_ = *testing::OpenStore(GetParam(), *where);
//   }
#ifndef FMPC_TESTING_STORE_BACKENDS_H_
#define FMPC_TESTING_STORE_BACKENDS_H_

#include <array>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "storage/store.h"
#include "testing/postgres.h"
#include "testing/temp_dir.h"

namespace fmpc::testing {

inline const std::array<std::string, 2> kStoreBackends = {"sqlite", "postgresql"};

// Names each instance by its backend (…/sqlite, …/postgresql).
inline std::string BackendName(const ::testing::TestParamInfo<std::string>& info) {
  return info.param;
}

// Where a new, empty store of `backend` lives: a file `file` in `dir`, or a fresh database's URL;
// nullopt for "postgresql" when no test cluster is configured.
std::optional<std::string> NewStoreLocation(const std::string& backend, const TempDir& dir,
                                            const std::string& file);

// Opens (creating) the store of `backend` at `where`, with default options.
absl::StatusOr<std::unique_ptr<Store>> OpenStore(const std::string& backend,
                                                 const std::string& where);

// The fixture of a storage suite on a backend the derived class names: a new store opened by
// OpenNewStore (from SetUp), reopened on the same file or database by Reopen.
class StoreFixture : public ::testing::Test {
 protected:
  virtual std::string Backend() const = 0;
  // Opens a new, empty store (a file `file` for SQLite). False when Backend() is "postgresql"
  // and no test cluster is configured: the caller then skips with kNoPostgres.
  bool OpenNewStore(const std::string& file);
  // Closes the store and opens it again on the same file or database.
  void Reopen();
  // For the tests of what only the SQLite file has (Backend() "sqlite"): the store as the file
  // it is, and the options it was opened with.
  SqliteStore& sqlite() { return static_cast<SqliteStore&>(*store_); }
  SqliteStoreOptions FileOptions() const;

  TempDir dir_;
  std::string where_;
  std::unique_ptr<Store> store_;
};

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_STORE_BACKENDS_H_
