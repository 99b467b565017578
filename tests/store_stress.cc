// A process of the concurrency test (rulebase_concurrency_test.cc), through the Store API:
//
//   store_stress init DB                 create the database
//   store_stress write DB W BATCHES K    commit BATCHES batches of K distinct rules named
//                                        wW.bB.K (one AddRules each)
//   store_stress read DB SECONDS         poll the head rule set until SECONDS pass or the file
//                                        DB.stop exists; parse and compile every set seen and
//                                        check that each batch is in it whole or not at all and
//                                        that no batch disappears
//
// Prints one line and exits 0 on success; prints the error and exits 1 otherwise (a busy
// database is such an error: the store must wait for the other writers).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <thread>

#include "rulebase/compiled.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "rulebase/store.h"

namespace {

using namespace rbs::rulebase;

const Schema& Highway() {
  static const Schema s = [] {
    std::string error;
    std::optional<Schema> h = LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json",
                                             &error);
    if (!h) {
      std::fprintf(stderr, "schema: %s\n", error.c_str());
      std::exit(1);
    }
    return *h;
  }();
  return s;
}

// A rule with a condition no other writer or batch uses.
std::string RuleText(int writer, int batch, int k, int per_batch) {
  const int idx = (writer * 1000 + batch) * per_batch + k;
  const char* features[] = {"ego.vx", "ego.vy", "ego.y"};
  char text[256];
  std::snprintf(text, sizeof text, "rule w%d.b%d.r%d: forbid faster when %s > %d.%04d\n", writer,
                batch, k, features[idx % 3], idx % 30, idx);
  return text;
}

int Write(const std::string& db, int writer, int batches, int per_batch) {
  StoreOptions o;
  o.actor = "writer" + std::to_string(writer);
  std::unique_ptr<Store> store = Store::Open(db, Highway(), o);
  for (int b = 0; b < batches; ++b) {
    std::string text;
    for (int k = 0; k < per_batch; ++k) text += RuleText(writer, b, k, per_batch);
    RuleParseResult r = ParseRules(text, "stress.rules", Highway());
    if (!r.ok()) {
      std::fprintf(stderr, "%s", r.ErrorText().c_str());
      return 1;
    }
    std::vector<NewRule> rules;
    for (Rule& rule : r.rules) {
      NewRule n;
      n.rule = std::move(rule);
      n.author = o.actor;
      CheckRecord c;
      c.kind = "duplicate";
      c.result = "pass";
      n.checks.push_back(c);
      rules.push_back(std::move(n));
    }
    store->AddRules(rules, "writer " + std::to_string(writer) + " batch " + std::to_string(b));
  }
  std::printf("writer %d committed %d rules\n", writer, batches * per_batch);
  return 0;
}

int Read(const std::string& db, double seconds) {
  StoreOptions o;
  o.read_only = true;
  std::unique_ptr<Store> store = Store::Open(db, Highway(), o);
  const auto start = std::chrono::steady_clock::now();
  std::set<std::string> last_batches;
  int snapshots = 0, polls = 0;
  bool first = true;
  while (true) {
    const bool stop = std::filesystem::exists(db + ".stop");
    if (first || store->Changed() || stop) {
      first = false;
      const std::vector<RuleRecord> active = store->ActiveRules();
      std::vector<Rule> rules;
      std::map<std::string, int> per_batch;
      for (const RuleRecord& rec : active) {
        RuleParseResult r = ParseRules(rec.canonical, db + ":" + rec.name, Highway());
        if (!r.ok() || r.rules.size() != 1) {
          std::fprintf(stderr, "stored rule %s does not parse\n", rec.name.c_str());
          return 1;
        }
        rules.push_back(std::move(r.rules[0]));
        ++per_batch[rec.name.substr(0, rec.name.rfind('.'))];
      }
      const auto shield = CompiledShield::Compile(Highway(), std::move(rules));
      if (shield->rules().size() != active.size()) {
        std::fprintf(stderr, "compiled %zu of %zu rules\n", shield->rules().size(),
                     active.size());
        return 1;
      }
      std::set<std::string> batches;
      for (const auto& [batch, n] : per_batch) {
        if (n != 5) {
          std::fprintf(stderr, "a reader saw batch %s with %d of its 5 rules\n", batch.c_str(), n);
          return 1;
        }
        batches.insert(batch);
      }
      for (const std::string& b : last_batches) {
        if (!batches.count(b)) {
          std::fprintf(stderr, "batch %s disappeared from the head rule set\n", b.c_str());
          return 1;
        }
      }
      last_batches = batches;
      ++snapshots;
    }
    ++polls;
    if (stop || std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
                    seconds) {
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  std::printf("reader saw %d rule sets in %d polls, the last with %zu batches\n", snapshots, polls,
              last_batches.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "init" && argc == 3) {
      Store::Open(argv[2], Highway());
      return 0;
    }
    if (mode == "write" && argc == 6) {
      return Write(argv[2], std::stoi(argv[3]), std::stoi(argv[4]), std::stoi(argv[5]));
    }
    if (mode == "read" && argc == 4) return Read(argv[2], std::stod(argv[3]));
    std::fprintf(stderr, "usage: store_stress init DB | write DB W BATCHES K | read DB SECONDS\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
