// `rbs schema`: the observation's feature schema (sim::FeatureSchema()).
#include <cstdio>
#include <string>

#include "cli/args.h"
#include "cli/commands.h"
#include "loop/sim_env.h"
#include "sim/observation.h"
#include "sim/world.h"

namespace rbs::cli {

int RunSchema(int argc, char** argv) {
  Options opts("rbs schema", "print the observation's feature schema (what rules are written on)");
  opts.Flag("task", "", "also show the task's valid actions and one-hot feature");
  opts.Switch("json", "the schema as JSON (the format of examples/schemas/highway.json)");
  if (!opts.Parse(argc, argv)) return kOk;
  std::string task;
  if (opts.Has("task")) {
    task = opts.GetChoice("task", {"highway", "merge", "ego_merge", "intersection", "two_way",
                                   "u_turn"});
  }
  if (opts.Has("json")) {
    std::fputs(sim::FeatureSchemaJson().c_str(), stdout);
    return kOk;
  }
  const auto& schema = sim::FeatureSchema();
  std::printf("schema highway: %zu features, actions lane_left idle lane_right faster slower\n",
              schema.size());
  if (!task.empty()) {
    sim::World w = sim::World::Create(task, std::nullopt).value();
    w.Reset(0);
    std::printf("task %s: valid actions", task.c_str());
    for (int a = 0; a < sim::kActionCount; ++a) {
      if (w.ValidActions() & (1u << a)) {
        std::printf(" %s", std::string(sim::ActionRuleName(static_cast<sim::Action>(a))).c_str());
      }
    }
    std::printf("; one-hot feature task_%s = 1\n", task.c_str());
  }
  std::printf("%-4s %-22s %-10s %-5s %9s %9s %-4s %s\n", "#", "name", "group", "type", "lo", "hi",
              "unit", "meaning");
  for (size_t i = 0; i < schema.size(); ++i) {
    const sim::Feature& f = schema[i];
    std::printf("%-4zu %-22s %-10s %-5s %9g %9g %-4s %s\n", i, f.name.c_str(), f.group.c_str(),
                f.is_bool ? "bool" : "real", f.lo, f.hi, f.unit.c_str(), f.doc.c_str());
  }
  // The domain invariants: facts every observation satisfies, assumed by the verifier.
  const rulebase::Schema& rs = loop::HighwaySchema();
  std::printf("\ninvariants (every observation satisfies them; the verifier assumes them):\n");
  for (const rulebase::Invariant& inv : rs.invariants()) {
    std::printf("  %-13s %s\n", rulebase::InvariantKindName(inv.kind),
                rs.InvariantText(inv).c_str());
  }
  return kOk;
}

}  // namespace rbs::cli
