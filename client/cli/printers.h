// How `fmpc` prints answers for people (with --json, proto3 JSON instead): tables of models,
// rule-set statistics and their validation, samples and the audit trail of moves.
#ifndef FMPC_CLIENT_CLI_PRINTERS_H_
#define FMPC_CLIENT_CLI_PRINTERS_H_

#include <vector>

#include "fmpc/v1/control.pb.h"
#include "fmpc/v1/historian.pb.h"
#include "fmpc/v1/models.pb.h"

namespace fmpc::cli {

// Several tags side by side, one row per timestamp of any of them; a cell that is not GOOD says
// its quality, a tag without a sample at that time is blank.
void PrintAligned(const fmpc::v1::QueryResponse& r);
// The audit trail, oldest first (the server answers newest first).
void PrintMoves(const fmpc::v1::ListMovesResponse& r);
void PrintModels(const std::vector<const fmpc::v1::Model*>& models);
// How CreateModel chose the orders: each input's dead time, then every ARX tried.
void PrintOrdersChoice(const fmpc::v1::OrdersChoice& c);
// The hold-out table of a rebuild: the new version, the ARX baseline and the version it was
// to replace, per output, in engineering units and % of span; then the gate's verdict.
void PrintValidation(const fmpc::v1::ValidationReport& v);
void PrintStats(const fmpc::v1::BuildStatistics& s);

}  // namespace fmpc::cli

#endif  // FMPC_CLIENT_CLI_PRINTERS_H_
