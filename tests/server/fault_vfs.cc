// The storage-fault shim: a sqlite3_vfs over the default one that fails writes and syncs on
// command, or keeps unsynced writes in memory so that a kill -9 is a power loss. The protocol
// and its limits are in fault_vfs.h.
#include "tests/server/fault_vfs.h"

#include <sqlite3.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace fmpc::testing {
namespace {

enum class FileKind { kMain, kWal, kOther };

struct Control {
  bool fail_write = false;
  bool fail_sync = false;
  bool on_main = true;
  bool on_wal = true;
  bool enospc = false;
  int64_t after = 0;
  int64_t count = 0;  // 0: every matching call after `after`
};

struct Extent {
  sqlite3_int64 offset;
  std::string bytes;
  sqlite3_int64 end() const { return offset + static_cast<sqlite3_int64>(bytes.size()); }
};

struct Shim {
  std::mutex mu;
  sqlite3_vfs* real = nullptr;
  std::string control_path;
  struct stat control_stat {};
  bool control_seen = false;
  Control control;
  int64_t matched = 0;  // matching calls since the control line was read
  int64_t injected = 0;
  bool power_loss = false;
  std::mt19937_64 random;
  // Unsynced writes by path, in write order: the page cache every handle of the path shares.
  std::map<std::string, std::vector<Extent>> pending;
};

Shim& TheShim() {
  static Shim* shim = new Shim;  // never destroyed: SQLite may use it until the process ends
  return *shim;
}

struct FaultFile {
  sqlite3_file base;
  FileKind kind;
  bool buffered;
  std::string* path;  // owned; sqlite3_file memory is raw, so the string lives on the heap
  sqlite3_file* real;
};

constexpr size_t kHeader = (sizeof(FaultFile) + 15) & ~size_t{15};

FaultFile* Fault(sqlite3_file* f) { return reinterpret_cast<FaultFile*>(f); }
sqlite3_file* Real(sqlite3_file* f) { return Fault(f)->real; }

Control ParseControl(const std::string& text) {
  Control c;
  std::istringstream words(text);
  std::string word;
  while (words >> word) {
    const size_t eq = word.find('=');
    const std::string key = word.substr(0, eq);
    const std::string value = eq == std::string::npos ? "" : word.substr(eq + 1);
    if (key == "fail") {
      c.fail_write = value.find("write") != std::string::npos;
      c.fail_sync = value.find("sync") != std::string::npos;
    } else if (key == "file") {
      c.on_main = value == "main" || value == "any";
      c.on_wal = value == "wal" || value == "any";
    } else if (key == "error") {
      c.enospc = value == "enospc";
    } else if (key == "after") {
      c.after = std::atoll(value.c_str());
    } else if (key == "count") {
      c.count = std::atoll(value.c_str());
    }
  }
  return c;
}

// Re-reads the control line when the file was replaced (caller holds mu).
void RefreshControl(Shim& s) {
  struct stat st {};
  if (::stat(s.control_path.c_str(), &st) != 0) {
    if (s.control_seen) s.control = Control{};
    s.control_seen = false;
    return;
  }
  if (s.control_seen && st.st_ino == s.control_stat.st_ino &&
      st.st_mtim.tv_sec == s.control_stat.st_mtim.tv_sec &&
      st.st_mtim.tv_nsec == s.control_stat.st_mtim.tv_nsec &&
      st.st_size == s.control_stat.st_size) {
    return;
  }
  std::ifstream in(s.control_path);
  std::stringstream text;
  text << in.rdbuf();
  s.control = ParseControl(text.str());
  s.control_stat = st;
  s.control_seen = true;
  s.matched = 0;
}

// SQLITE_OK, or the error the control line asks this call to fail with.
int InjectedError(FileKind kind, bool sync) {
  Shim& s = TheShim();
  std::lock_guard<std::mutex> lock(s.mu);
  if (s.control_path.empty()) return SQLITE_OK;
  RefreshControl(s);
  const Control& c = s.control;
  if (!(sync ? c.fail_sync : c.fail_write)) return SQLITE_OK;
  if (!(kind == FileKind::kMain ? c.on_main : kind == FileKind::kWal ? c.on_wal : false)) {
    return SQLITE_OK;
  }
  const int64_t n = s.matched++;
  if (n < c.after || (c.count > 0 && n >= c.after + c.count)) return SQLITE_OK;
  ++s.injected;
  std::ofstream(s.control_path + ".hits", std::ios::trunc) << s.injected << "\n";
  if (sync) return SQLITE_IOERR_FSYNC;
  return c.enospc ? SQLITE_FULL : SQLITE_IOERR_WRITE;
}

// --- buffered (power-loss) I/O; every function is called with mu held -----------------------

sqlite3_int64 PendingEnd(const std::vector<Extent>& extents) {
  sqlite3_int64 end = 0;
  for (const Extent& e : extents) end = std::max(end, e.end());
  return end;
}

// Copies the overlap of `e` and [offset, offset + n) into `buffer` (reads) or from it (writes).
void Overlap(Extent& e, char* buffer, sqlite3_int64 offset, sqlite3_int64 n, bool into_buffer) {
  const sqlite3_int64 lo = std::max(offset, e.offset);
  const sqlite3_int64 hi = std::min(offset + n, e.end());
  if (lo >= hi) return;
  char* in_extent = e.bytes.data() + (lo - e.offset);
  char* in_buffer = buffer + (lo - offset);
  if (into_buffer) {
    std::memcpy(in_buffer, in_extent, static_cast<size_t>(hi - lo));
  } else {
    std::memcpy(in_extent, in_buffer, static_cast<size_t>(hi - lo));
  }
}

int Flush(sqlite3_file* real, std::vector<Extent>& extents) {
  for (const Extent& e : extents) {
    const int rc =
        real->pMethods->xWrite(real, e.bytes.data(), static_cast<int>(e.bytes.size()), e.offset);
    if (rc != SQLITE_OK) return rc;
  }
  extents.clear();
  return SQLITE_OK;
}

int BufferedWrite(FaultFile* f, const void* data, int n, sqlite3_int64 offset) {
  Shim& s = TheShim();
  std::vector<Extent>& extents = s.pending[*f->path];
  // Later bytes win over earlier unsynced ones whichever way they reach the disk.
  char* bytes = static_cast<char*>(const_cast<void*>(data));
  for (Extent& e : extents) Overlap(e, bytes, offset, n, /*into_buffer=*/false);
  if (std::uniform_int_distribution<int>(0, 3)(s.random) == 0) {
    return f->real->pMethods->xWrite(f->real, data, n, offset);
  }
  for (Extent& e : extents) {
    if (e.offset <= offset && offset + n <= e.end()) return SQLITE_OK;  // updated in place above
  }
  extents.push_back(Extent{offset, std::string(bytes, static_cast<size_t>(n))});
  return SQLITE_OK;
}

int BufferedRead(FaultFile* f, void* data, int n, sqlite3_int64 offset) {
  Shim& s = TheShim();
  int rc = f->real->pMethods->xRead(f->real, data, n, offset);
  if (rc != SQLITE_OK && rc != SQLITE_IOERR_SHORT_READ) return rc;
  auto it = s.pending.find(*f->path);
  if (it == s.pending.end()) return rc;
  for (Extent& e : it->second) Overlap(e, static_cast<char*>(data), offset, n, true);
  if (rc == SQLITE_IOERR_SHORT_READ && offset + n <= PendingEnd(it->second)) rc = SQLITE_OK;
  return rc;
}

// --- io methods ---------------------------------------------------------------------------

int Close(sqlite3_file* f) {
  // Unsynced writes stay in the shared buffer: closing a file does not write its page cache.
  const int rc = Real(f)->pMethods != nullptr ? Real(f)->pMethods->xClose(Real(f)) : SQLITE_OK;
  delete Fault(f)->path;
  Fault(f)->path = nullptr;
  return rc;
}

int Read(sqlite3_file* f, void* data, int n, sqlite3_int64 offset) {
  if (!Fault(f)->buffered) return Real(f)->pMethods->xRead(Real(f), data, n, offset);
  std::lock_guard<std::mutex> lock(TheShim().mu);
  return BufferedRead(Fault(f), data, n, offset);
}

int Write(sqlite3_file* f, const void* data, int n, sqlite3_int64 offset) {
  if (const int rc = InjectedError(Fault(f)->kind, /*sync=*/false); rc != SQLITE_OK) return rc;
  if (!Fault(f)->buffered) return Real(f)->pMethods->xWrite(Real(f), data, n, offset);
  std::lock_guard<std::mutex> lock(TheShim().mu);
  return BufferedWrite(Fault(f), data, n, offset);
}

int Truncate(sqlite3_file* f, sqlite3_int64 size) {
  if (Fault(f)->buffered) {
    std::lock_guard<std::mutex> lock(TheShim().mu);
    std::vector<Extent>& extents = TheShim().pending[*Fault(f)->path];
    extents.erase(std::remove_if(extents.begin(), extents.end(),
                                 [size](const Extent& e) { return e.offset >= size; }),
                  extents.end());
    for (Extent& e : extents) {
      if (e.end() > size) e.bytes.resize(static_cast<size_t>(size - e.offset));
    }
  }
  return Real(f)->pMethods->xTruncate(Real(f), size);
}

int Sync(sqlite3_file* f, int flags) {
  if (const int rc = InjectedError(Fault(f)->kind, /*sync=*/true); rc != SQLITE_OK) return rc;
  if (Fault(f)->buffered) {
    std::lock_guard<std::mutex> lock(TheShim().mu);
    if (const int rc = Flush(Real(f), TheShim().pending[*Fault(f)->path]); rc != SQLITE_OK) {
      return rc;
    }
  }
  return Real(f)->pMethods->xSync(Real(f), flags);
}

int FileSize(sqlite3_file* f, sqlite3_int64* size) {
  const int rc = Real(f)->pMethods->xFileSize(Real(f), size);
  if (rc != SQLITE_OK || !Fault(f)->buffered) return rc;
  std::lock_guard<std::mutex> lock(TheShim().mu);
  auto it = TheShim().pending.find(*Fault(f)->path);
  if (it != TheShim().pending.end()) *size = std::max(*size, PendingEnd(it->second));
  return SQLITE_OK;
}

int Lock(sqlite3_file* f, int level) { return Real(f)->pMethods->xLock(Real(f), level); }
int Unlock(sqlite3_file* f, int level) { return Real(f)->pMethods->xUnlock(Real(f), level); }
int CheckReservedLock(sqlite3_file* f, int* out) {
  return Real(f)->pMethods->xCheckReservedLock(Real(f), out);
}
int FileControl(sqlite3_file* f, int op, void* arg) {
  return Real(f)->pMethods->xFileControl(Real(f), op, arg);
}
int SectorSize(sqlite3_file* f) { return Real(f)->pMethods->xSectorSize(Real(f)); }
int DeviceCharacteristics(sqlite3_file* f) {
  return Real(f)->pMethods->xDeviceCharacteristics(Real(f));
}
int ShmMap(sqlite3_file* f, int region, int size, int extend, void volatile** out) {
  return Real(f)->pMethods->xShmMap(Real(f), region, size, extend, out);
}
int ShmLock(sqlite3_file* f, int offset, int n, int flags) {
  return Real(f)->pMethods->xShmLock(Real(f), offset, n, flags);
}
void ShmBarrier(sqlite3_file* f) { Real(f)->pMethods->xShmBarrier(Real(f)); }
int ShmUnmap(sqlite3_file* f, int remove) { return Real(f)->pMethods->xShmUnmap(Real(f), remove); }
// Nothing is memory-mapped: every read goes through Read and sees the buffers.
int Fetch(sqlite3_file*, sqlite3_int64, int, void** out) {
  *out = nullptr;
  return SQLITE_OK;
}
int Unfetch(sqlite3_file*, sqlite3_int64, void*) { return SQLITE_OK; }

const sqlite3_io_methods kMethods = {
    3,
    Close,
    Read,
    Write,
    Truncate,
    Sync,
    FileSize,
    Lock,
    Unlock,
    CheckReservedLock,
    FileControl,
    SectorSize,
    DeviceCharacteristics,
    ShmMap,
    ShmLock,
    ShmBarrier,
    ShmUnmap,
    Fetch,
    Unfetch,
};

// --- the VFS ------------------------------------------------------------------------------

int Open(sqlite3_vfs* vfs, const char* name, sqlite3_file* file, int flags, int* out_flags) {
  sqlite3_vfs* real = static_cast<sqlite3_vfs*>(vfs->pAppData);
  FaultFile* f = Fault(file);
  f->base.pMethods = nullptr;
  f->real = reinterpret_cast<sqlite3_file*>(reinterpret_cast<char*>(file) + kHeader);
  f->real->pMethods = nullptr;
  f->path = nullptr;
  const int rc = real->xOpen(real, name, f->real, flags, out_flags);
  if (rc != SQLITE_OK) return rc;
  f->kind = (flags & SQLITE_OPEN_MAIN_DB) != 0 ? FileKind::kMain
            : (flags & SQLITE_OPEN_WAL) != 0   ? FileKind::kWal
                                               : FileKind::kOther;
  f->buffered = TheShim().power_loss && f->kind != FileKind::kOther && name != nullptr;
  f->path = new std::string(name != nullptr ? name : "");
  f->base.pMethods = &kMethods;
  return SQLITE_OK;
}

int Delete(sqlite3_vfs* vfs, const char* name, int sync_dir) {
  {
    std::lock_guard<std::mutex> lock(TheShim().mu);
    TheShim().pending.erase(name);
  }
  sqlite3_vfs* real = static_cast<sqlite3_vfs*>(vfs->pAppData);
  return real->xDelete(real, name, sync_dir);
}

sqlite3_vfs* RealOf(sqlite3_vfs* vfs) { return static_cast<sqlite3_vfs*>(vfs->pAppData); }

int Access(sqlite3_vfs* v, const char* n, int flags, int* out) {
  return RealOf(v)->xAccess(RealOf(v), n, flags, out);
}
int FullPathname(sqlite3_vfs* v, const char* n, int size, char* out) {
  return RealOf(v)->xFullPathname(RealOf(v), n, size, out);
}
void* DlOpen(sqlite3_vfs* v, const char* n) { return RealOf(v)->xDlOpen(RealOf(v), n); }
void DlError(sqlite3_vfs* v, int n, char* out) { RealOf(v)->xDlError(RealOf(v), n, out); }
void (*DlSym(sqlite3_vfs* v, void* h, const char* n))(void) {
  return RealOf(v)->xDlSym(RealOf(v), h, n);
}
void DlClose(sqlite3_vfs* v, void* h) { RealOf(v)->xDlClose(RealOf(v), h); }
int Randomness(sqlite3_vfs* v, int n, char* out) {
  return RealOf(v)->xRandomness(RealOf(v), n, out);
}
int Sleep(sqlite3_vfs* v, int us) { return RealOf(v)->xSleep(RealOf(v), us); }
int CurrentTime(sqlite3_vfs* v, double* out) { return RealOf(v)->xCurrentTime(RealOf(v), out); }
int GetLastError(sqlite3_vfs* v, int n, char* out) {
  return RealOf(v)->xGetLastError(RealOf(v), n, out);
}
int CurrentTimeInt64(sqlite3_vfs* v, sqlite3_int64* out) {
  return RealOf(v)->xCurrentTimeInt64(RealOf(v), out);
}

// Registers the shim as the default VFS before main, when the environment asks for it.
struct Registration {
  Registration() {
    const char* control = std::getenv(kFaultVfsControlEnv);
    const char* power_loss = std::getenv(kFaultVfsPowerLossEnv);
    const unsigned long long seed =
        power_loss != nullptr ? std::strtoull(power_loss, nullptr, 10) : 0;
    if ((control == nullptr || *control == '\0') && seed == 0) return;
    Shim& s = TheShim();
    s.real = sqlite3_vfs_find(nullptr);
    if (s.real == nullptr) return;
    s.control_path = control != nullptr ? control : "";
    // The count goes on across restarts of the server on the same control file.
    if (!s.control_path.empty()) std::ifstream(s.control_path + ".hits") >> s.injected;
    s.power_loss = seed != 0;
    s.random.seed(seed);
    static sqlite3_vfs vfs;
    vfs.iVersion = 2;
    vfs.szOsFile = static_cast<int>(kHeader) + s.real->szOsFile;
    vfs.mxPathname = s.real->mxPathname;
    vfs.zName = "fmpc-fault";
    vfs.pAppData = s.real;
    vfs.xOpen = Open;
    vfs.xDelete = Delete;
    vfs.xAccess = Access;
    vfs.xFullPathname = FullPathname;
    vfs.xDlOpen = DlOpen;
    vfs.xDlError = DlError;
    vfs.xDlSym = DlSym;
    vfs.xDlClose = DlClose;
    vfs.xRandomness = Randomness;
    vfs.xSleep = Sleep;
    vfs.xCurrentTime = CurrentTime;
    vfs.xGetLastError = GetLastError;
    vfs.xCurrentTimeInt64 = CurrentTimeInt64;
    sqlite3_vfs_register(&vfs, /*makeDflt=*/1);
  }
};
const Registration kRegistration;

}  // namespace
}  // namespace fmpc::testing
