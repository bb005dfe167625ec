// Store: everything a server keeps in its database behind one object — the historian samples,
// the models and their versioned rule sets, the audit of moves and the rebuild locks.
//
// Implementations: SqliteStore (storage/sqlite_store.h, one file, one process: the embedded
// default) and PgStore (storage/postgres/pg_store.h, PostgreSQL, shared by every replica).
// Both keep the same contract (tests/storage/store_contract_test.cc runs it against both).
#ifndef FMPC_STORAGE_STORE_H_
#define FMPC_STORAGE_STORE_H_

#include "storage/move_audit.h"
#include "storage/rebuild_locks.h"
#include "storage/rule_set_repository.h"
#include "storage/sample_store.h"

namespace fmpc {

class Store : public SampleStore,
              public RuleSetRepository,
              public MoveAudit,
              public RebuildLocks {};

}  // namespace fmpc

#endif  // FMPC_STORAGE_STORE_H_
