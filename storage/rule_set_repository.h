// RuleSetRepository: models and their versioned rule sets, with an active pointer per model.
//
// Storage does not interpret a model's spec or a rule set's BLOBs: the server stores the
// serialized fmpc.v1.ModelSpec as `spec`, the core binary encodings as `r_blob`, `s_blob` and
// `arx_blob`, and the serialized validation report as `validation`; storage keeps them
// byte-exact.
//
// Versions: per model, assigned by AddRuleSet, starting at 1, increasing, never reused for that
// model (a model deleted and created again is a new model and starts at 1 again).
// Activation history: every activation (AddRuleSet with activate, ActivateRuleSet) pushes the
// version onto the model's history; RollbackRuleSet pops the newest entry and the one below it
// becomes active again. Activation and rollback are single transactions: a crash at any point
// leaves either the old or the new pointer, never a pointer to an incomplete version.
//
// Thread-safety: every method may be called from any thread concurrently.
#ifndef FMPC_STORAGE_RULE_SET_REPOSITORY_H_
#define FMPC_STORAGE_RULE_SET_REPOSITORY_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace fmpc {

inline constexpr size_t kMaxModelNameBytes = 128;

struct ModelRecord {
  std::string name;            // 1..kMaxModelNameBytes of [A-Za-z0-9_.-].
  std::string spec;            // Opaque bytes (the server's serialized ModelSpec).
  int64_t created_us = 0;      // µs UTC, server clock.
  int64_t updated_us = 0;      // Last change of the row or of its active pointer, µs UTC.
  int64_t active_version = 0;  // 0 when no rule set is active.
};

// One tag a model uses, with its engineering unit; CreateModel registers these with the
// historian so that ListTags reports units.
struct TagUnit {
  std::string tag;
  std::string unit;  // Empty = leave the stored unit unchanged.
};

// Build statistics stored with a rule set (mirror of fmpc.v1.BuildStatistics).
struct RuleSetStats {
  int64_t raw_rule_count = 0;          // |R|
  int64_t incremental_rule_count = 0;  // |R2|
  int64_t fractal_rule_count = 0;      // |S|, quiescent included
  int64_t quiescent_rule_count = 0;
  double fractal_dimension = 0.0;  // D of eq. 12; NaN round-trips as NaN.
  int64_t r_memory_bytes = 0;
  int64_t s_memory_bytes = 0;
  double build_seconds = 0.0;
  int64_t samples_used = 0;
  int64_t segments = 0;

  friend bool operator==(const RuleSetStats&, const RuleSetStats&) = default;
};

// What the caller supplies for a new version.
struct NewRuleSet {
  int32_t mode = 0;     // The server's similarity-mode enum value (fmpc.v1.SimilarityMode).
  int64_t from_us = 0;  // Historian range the set was built from, µs UTC.
  int64_t to_us = 0;
  RuleSetStats stats;
  std::string r_blob;      // Encoded R (may be empty).
  std::string s_blob;      // Encoded S (may be empty).
  std::string arx_blob;    // Encoded ARX baseline (may be empty).
  std::string lmn_blob;    // Encoded local model network (may be empty).
  std::string validation;  // Opaque validation report (the server's serialized message).
};

// A stored version without its BLOBs (cheap to list).
struct RuleSetInfo {
  std::string model;
  int64_t version = 0;
  int64_t created_us = 0;
  int32_t mode = 0;
  int64_t from_us = 0;
  int64_t to_us = 0;
  RuleSetStats stats;
  int64_t r_blob_bytes = 0;
  int64_t s_blob_bytes = 0;
  std::string validation;  // As stored with the version (empty for versions without one).
  bool active = false;
};

struct RuleSet {
  RuleSetInfo info;
  std::string r_blob;
  std::string s_blob;
  std::string arx_blob;
  std::string lmn_blob;
};

struct Activation {
  int64_t active_version = 0;    // After the call.
  int64_t previous_version = 0;  // Before the call; 0 when none.
};

// Validates a model name; INVALID_ARGUMENT naming `field`.
absl::Status ValidateModelName(std::string_view name, std::string_view field = "name");

// The RuleSetInfo of `set` as AddRuleSet stores it for `model` at `created_us`: everything but
// the version and whether it is active, which the store decides.
RuleSetInfo InfoOfNewRuleSet(std::string_view model, const NewRuleSet& set, int64_t created_us);

// What CreateModel checks before it stores anything, in every store: the name, and each tag as
// a sample's tag would be checked (INVALID_ARGUMENT naming "tags[i]").
absl::Status ValidateNewModel(std::string_view name, const std::vector<TagUnit>& tags);

class RuleSetRepository {
 public:
  virtual ~RuleSetRepository() = default;

  // ALREADY_EXISTS "name: model 'x' already exists"; INVALID_ARGUMENT for a malformed name or tag.
  virtual absl::StatusOr<ModelRecord> CreateModel(std::string_view name, std::string_view spec,
                                                  const std::vector<TagUnit>& tags) = 0;
  // NOT_FOUND "model: no model named 'x'".
  virtual absl::StatusOr<ModelRecord> GetModel(std::string_view name) = 0;
  // Sorted by name.
  virtual absl::StatusOr<std::vector<ModelRecord>> ListModels() = 0;
  // Deletes the model, its rule sets and history in one transaction; returns the number of rule
  // sets deleted. NOT_FOUND if absent.
  virtual absl::StatusOr<int64_t> DeleteModel(std::string_view name) = 0;

  // Stores a new version in one transaction and, when `activate`, activates it in the same
  // transaction. Returns the stored info (version assigned). NOT_FOUND if the model is absent.
  virtual absl::StatusOr<RuleSetInfo> AddRuleSet(std::string_view model, const NewRuleSet& set,
                                                 bool activate) = 0;
  // Newest first. NOT_FOUND if the model is absent.
  virtual absl::StatusOr<std::vector<RuleSetInfo>> ListRuleSets(std::string_view model) = 0;
  // One version with its BLOBs; version 0 = the active one (FAILED_PRECONDITION
  // "model 'x': no active rule set" when none). NOT_FOUND for an absent model or version.
  virtual absl::StatusOr<RuleSet> GetRuleSet(std::string_view model, int64_t version) = 0;
  // Activates `version` (no-op when it is already active). NOT_FOUND for an absent model or
  // version; INVALID_ARGUMENT "version: must be >= 1, got 0".
  virtual absl::StatusOr<Activation> ActivateRuleSet(std::string_view model, int64_t version) = 0;
  // Undoes the newest activation. FAILED_PRECONDITION "model 'x': no earlier activation to roll
  // back to" when the history holds fewer than two entries.
  virtual absl::StatusOr<Activation> RollbackRuleSet(std::string_view model) = 0;
};

}  // namespace fmpc

#endif  // FMPC_STORAGE_RULE_SET_REPOSITORY_H_
