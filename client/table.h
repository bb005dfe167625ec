// Plain-text tables for people (`fmpc ... ` without --json): columns padded to their widest
// cell, a header row and a rule under it.
#ifndef FMPC_CLIENT_TABLE_H_
#define FMPC_CLIENT_TABLE_H_

#include <ostream>
#include <string>
#include <vector>

namespace fmpc {

class Table {
 public:
  explicit Table(std::vector<std::string> header) : header_(std::move(header)) {}
  void AddRow(std::vector<std::string> row) { rows_.push_back(std::move(row)); }
  void Print(std::ostream& out) const;

 private:
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
};

}  // namespace fmpc

#endif  // FMPC_CLIENT_TABLE_H_
