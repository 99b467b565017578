#pragma once
// The expert-library replay of bench/solver_bench (see solver_library.cc).
#include <cstdint>
#include <string>

namespace rbs::bench {

struct LibraryReplayOptions {
  std::string schema_path;     // examples/schemas/highway.json
  std::string library_path;    // examples/rules/highway.rules
  std::string db_path;         // an rbs database whose logged transitions are scanned; "" = none
  std::string order = "file";  // "file", "shuffle", or comma-separated rule names
  std::uint64_t shuffle_seed = 1;
  bool search_first = true;  // VerifierOptions::search_first
  unsigned watchdog_ms = 30'000;
};

// Prints one line per submitted rule and a summary; returns a process exit code.
int ReplayLibrary(const LibraryReplayOptions& options);

}  // namespace rbs::bench
