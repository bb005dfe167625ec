// The fuzz targets without libFuzzer, for the normal build and CI: every input of the corpus
// folders, then random mutations of them for a bounded time. No coverage guidance and no
// sanitizer (deploy/fuzz.sh is the guided run), but every target's own contract checks and any
// crash fail the run, and the input that crashed is written to the working folder.
//
//   fmpc_fuzz_smoke TARGET SECONDS DIR...      (FMPC_FUZZ_SEED replays a run's mutations)
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using FuzzTarget = int (*)(const uint8_t*, size_t);

// Each target's LLVMFuzzerTestOneInput, renamed at compile time (fuzz/CMakeLists.txt).
extern "C" int FmpcFuzzRawRuleSetBlob(const uint8_t*, size_t);
extern "C" int FmpcFuzzFractalRuleSetBlob(const uint8_t*, size_t);
extern "C" int FmpcFuzzPredictRequest(const uint8_t*, size_t);
extern "C" int FmpcFuzzOptimizeMoveRequest(const uint8_t*, size_t);
extern "C" int FmpcFuzzIngestBatch(const uint8_t*, size_t);
extern "C" int FmpcFuzzCsvSamples(const uint8_t*, size_t);
extern "C" int FmpcFuzzGrpcRequest(const uint8_t*, size_t);

namespace {

struct Target {
  const char* name;
  FuzzTarget run;
};

constexpr Target kTargets[] = {
    {"raw_rule_set_blob", FmpcFuzzRawRuleSetBlob},
    {"fractal_rule_set_blob", FmpcFuzzFractalRuleSetBlob},
    {"predict_request", FmpcFuzzPredictRequest},
    {"optimize_move_request", FmpcFuzzOptimizeMoveRequest},
    {"ingest_batch", FmpcFuzzIngestBatch},
    {"csv_samples", FmpcFuzzCsvSamples},
    {"grpc_request", FmpcFuzzGrpcRequest},
};

// The input being run, for the crash handler (written before each run, read only on a crash).
const uint8_t* volatile g_input = nullptr;
volatile size_t g_input_size = 0;
char g_artifact[256] = "fuzz-smoke-crash";

void OnCrash(int signal_number) {
  const int fd = ::open(g_artifact, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd >= 0) {
    if (g_input != nullptr) (void)!::write(fd, g_input, g_input_size);
    ::close(fd);
  }
  static const char kSaid[] = "fmpc_fuzz_smoke: crashed; the input is in the artifact file\n";
  (void)!::write(STDERR_FILENO, kSaid, sizeof(kSaid) - 1);
  ::signal(signal_number, SIG_DFL);
  ::raise(signal_number);
}

std::vector<std::string> ReadCorpus(int count, char** dirs) {
  std::vector<std::filesystem::path> files;
  for (int i = 0; i < count; ++i) {
    std::error_code error;
    for (const auto& entry : std::filesystem::directory_iterator(dirs[i], error)) {
      if (entry.is_regular_file()) files.push_back(entry.path());
    }
  }
  std::sort(files.begin(), files.end());
  std::vector<std::string> corpus;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    std::stringstream bytes;
    bytes << in.rdbuf();
    corpus.push_back(bytes.str());
  }
  return corpus;
}

// One to four byte-level edits of a corpus input, libFuzzer's basic kinds without its guidance.
std::string Mutate(const std::vector<std::string>& corpus, std::mt19937_64& random) {
  auto pick = [&random](size_t n) {
    return n == 0 ? size_t{0} : std::uniform_int_distribution<size_t>(0, n - 1)(random);
  };
  std::string x = corpus.empty() ? std::string() : corpus[pick(corpus.size())];
  static const uint8_t kInteresting[] = {0x00, 0x01, 0x7f, 0x80, 0xff, 0x0a, 0x2c, 0x22};
  const int edits = 1 + static_cast<int>(pick(4));
  for (int e = 0; e < edits; ++e) {
    const size_t at = pick(x.size() + 1);
    switch (pick(7)) {
      case 0:
        if (!x.empty()) x[pick(x.size())] ^= static_cast<char>(1u << pick(8));
        break;
      case 1:
        if (!x.empty()) x[pick(x.size())] = static_cast<char>(pick(256));
        break;
      case 2:
        x.insert(at, 1, static_cast<char>(kInteresting[pick(sizeof(kInteresting))]));
        break;
      case 3:
        if (!x.empty()) x.erase(pick(x.size()), 1 + pick(8));
        break;
      case 4:
        x.resize(pick(x.size() + 1));
        break;
      case 5:
        if (!x.empty()) {
          const size_t from = pick(x.size());
          x.insert(at, x.substr(from, 1 + pick(16)));
        }
        break;
      default:
        if (!corpus.empty()) {
          const std::string& other = corpus[pick(corpus.size())];
          x = x.substr(0, at) + other.substr(std::min(other.size(), at));
        }
        break;
    }
  }
  return x;
}

void Run(FuzzTarget target, const std::string& input) {
  g_input = reinterpret_cast<const uint8_t*>(input.data());
  g_input_size = input.size();
  target(g_input, g_input_size);
  g_input = nullptr;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: fmpc_fuzz_smoke TARGET SECONDS DIR...\n");
    return 2;
  }
  const Target* target = nullptr;
  for (const Target& t : kTargets) {
    if (std::strcmp(t.name, argv[1]) == 0) target = &t;
  }
  const int seconds = std::atoi(argv[2]);
  if (target == nullptr || seconds < 0) {
    std::fprintf(stderr, "fmpc_fuzz_smoke: unknown target '%s' or bad SECONDS '%s'\n", argv[1],
                 argv[2]);
    return 2;
  }
  std::snprintf(g_artifact, sizeof(g_artifact), "fuzz-smoke-crash-%s", target->name);
  for (int s : {SIGSEGV, SIGABRT, SIGFPE, SIGBUS, SIGILL}) ::signal(s, OnCrash);
  const char* seed_text = std::getenv("FMPC_FUZZ_SEED");
  const uint64_t seed =
      seed_text != nullptr && *seed_text != '\0'
          ? std::strtoull(seed_text, nullptr, 10)
          : static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  std::mt19937_64 random(seed);

  const std::vector<std::string> corpus = ReadCorpus(argc - 3, argv + 3);
  for (const std::string& input : corpus) Run(target->run, input);
  int64_t mutated = 0;
  const auto stop = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  while (std::chrono::steady_clock::now() < stop) {
    Run(target->run, Mutate(corpus, random));
    ++mutated;
  }
  std::printf(
      "fmpc_fuzz_smoke %s: %zu corpus inputs, %lld mutated inputs in %d s, "
      "FMPC_FUZZ_SEED=%llu, no failure\n",
      target->name, corpus.size(), static_cast<long long>(mutated), seconds,
      static_cast<unsigned long long>(seed));
  std::fflush(stdout);
  _exit(0);  // the gRPC target's in-process server is not torn down at exit
}
