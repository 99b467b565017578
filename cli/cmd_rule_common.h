#pragma once
// Shared by `rbs rule`, `rbs log` and `rbs shield`: the --db and --schema options, opening the
// store, reading rule files and the active rules.
#include <memory>
#include <string>
#include <vector>

#include "cli/args.h"
#include "loop/rule_verification.h"
#include "loop/training_store.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "rulebase/store.h"

namespace rbs::cli {

// Adds --db PATH (default ./rbs.db) and --schema FILE (default: the built-in highway schema).
void AddStoreOptions(Options* opts);

// The schema of --schema, or the built-in highway schema. Throws UsageError for a bad file.
rulebase::Schema SchemaFromOptions(const Options& opts);

// Opens --db for `schema`. A missing file is created unless `must_exist`; errors of the store
// (foreign, newer, other schema) become UsageError.
std::unique_ptr<rulebase::Store> OpenStore(const Options& opts, const rulebase::Schema& schema,
                                           bool read_only, bool must_exist);

// True when --db names an existing file.
bool StoreExists(const Options& opts);

// Adds --prelude FILE (a rule file whose consts and defs the rule file may use; 'library': the
// expert library, found as loop::FindDataFile finds data files).
void AddPreludeOption(Options* opts);

// The prelude file of --prelude ("" when not given). Throws UsageError when 'library' is not
// found.
std::string PreludeFromOptions(const Options& opts);

// Parses and checks a rule file. On errors prints every diagnostic (FILE:LINE:COL: error: ...)
// to stderr and returns false. A `prelude_path` (--prelude) is a rule file whose consts and
// defs are read before the file (its rules are left out), so the file may use them: the
// library's ego-frame helpers, for instance. Diagnostics name the file and line they are in.
bool ReadRuleFile(const std::string& path, const rulebase::Schema& schema,
                  std::vector<rulebase::Rule>* rules, const std::string& prelude_path = "");

using loop::LoadActiveRules;

// Space-separated action names of a rule, in schema order.
std::string ActionNames(const rulebase::Rule& rule, const rulebase::Schema& schema);

// The review and verification of submitted rules (loop/rule_verification.h).
using loop::Forceable;
using loop::ReviewRules;
using loop::RuleReview;
using loop::RuleVerification;
using loop::VerifyRules;

}  // namespace rbs::cli
