// The storage-fault shim's protocol, shared by the shim (fault_vfs.cc, linked into the test-only
// server binary fmpc-server-fault-vfs) and the tests that drive it.
//
// fmpc-server-fault-vfs is fmpc-server's own main and libraries with one more translation unit:
// a sqlite3_vfs that wraps the default "unix" VFS and is registered as the default before main
// runs when FMPC_FAULT_VFS names a control file. Two modes:
//
// * Fault injection. The control file holds one line of space-separated words, re-read whenever
//   the file changes (write it with WriteFaultControl, which renames into place):
//     fail=write | fail=sync | fail=write,sync   which calls fail ("" or "none": none)
//     file=main | file=wal | file=any            on which file (default any)
//     error=eio | error=enospc                   a failing write returns SQLITE_IOERR_WRITE (EIO)
//                                                or SQLITE_FULL (ENOSPC), as the unix VFS does;
//                                                a failing sync is always SQLITE_IOERR_FSYNC
//     after=N                                    let N matching calls pass first (default 0)
//     count=N                                    fail N calls, then pass again (default: all)
//   Every injected failure increments the number in "<control>.hits" (kept across restarts).
//
// * Power loss (FMPC_FAULT_VFS_POWER_LOSS=SEED, nonzero). Writes to the database and WAL files
//   stay in the process (one buffer per path, shared by every connection, as the page cache is)
//   until an xSync of that file; a kill -9 of the server then loses every write not yet synced,
//   as a power cut loses the unsynced page cache. A random quarter of the writes (seeded) goes
//   through at once, since a real kernel also writes dirty pages back early and in any order.
//   Writes are never torn (SQLite's unix VFS claims powersafe overwrite). Deletes and truncates
//   take effect at once.
//
// Memory-mapped I/O is disabled through the shim (xFetch maps nothing), so every read sees the
// buffers.
#ifndef FMPC_TESTS_SERVER_FAULT_VFS_H_
#define FMPC_TESTS_SERVER_FAULT_VFS_H_

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

namespace fmpc::testing {

inline constexpr char kFaultVfsControlEnv[] = "FMPC_FAULT_VFS";
inline constexpr char kFaultVfsPowerLossEnv[] = "FMPC_FAULT_VFS_POWER_LOSS";

#ifdef FMPC_BINARY_DIR
inline std::string FaultVfsServerBinary() {
  return std::string(FMPC_BINARY_DIR) + "/tests/server/fmpc-server-fault-vfs";
}
#endif

// Replaces the control file atomically (the shim sees the old or the new line, never half).
inline bool WriteFaultControl(const std::string& path, const std::string& line) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << line << "\n";
    if (!out) return false;
  }
  return std::rename(tmp.c_str(), path.c_str()) == 0;
}

// Failures injected so far (0 before the first).
inline long FaultHits(const std::string& control_path) {
  std::ifstream in(control_path + ".hits");
  long hits = 0;
  in >> hits;
  return hits;
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_SERVER_FAULT_VFS_H_
