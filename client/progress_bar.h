// A one-line progress bar on stderr, drawn only when stderr is a terminal (isatty); otherwise
// silent, so scripts and logs get only the final result. Not thread-safe.
#ifndef FMPC_CLIENT_PROGRESS_BAR_H_
#define FMPC_CLIENT_PROGRESS_BAR_H_

#include <chrono>
#include <string>

namespace fmpc {

class ProgressBar {
 public:
  explicit ProgressBar(bool enabled);  // enabled && isatty(stderr)
  ~ProgressBar();                      // Done()

  // fraction in [0, 1]; redraws at most every 100 ms (and always at 1).
  void Update(double fraction, const std::string& label);
  // Ends the line.
  void Done();

 private:
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_;
};

}  // namespace fmpc

#endif  // FMPC_CLIENT_PROGRESS_BAR_H_
