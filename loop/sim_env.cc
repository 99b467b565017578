#include "loop/sim_env.h"

#include "loop/errors.h"
#include "rl/cartpole.h"
#include "sim/config.h"
#include "sim/observation.h"
#include "sim/world.h"

namespace rbs::loop {
namespace {

// sim::World as an rl::Env. The two-way task ends only on a crash (safe-rl.md section 1.2);
// like the authors' trainer (max_ep_len 500) every episode is truncated at kMaxEpisodeSteps.
class SimEnv : public rl::Env {
 public:
  explicit SimEnv(sim::World world) : world_(std::move(world)) {}

  int ActionCount() const override { return sim::kActionCount; }
  int ObservationSize() const override { return sim::kObservationSize; }
  void Reset(std::uint64_t seed, std::span<double> obs) override {
    world_.Reset(seed);
    world_.Observation(obs);
  }
  rl::StepResult Step(int action, std::span<double> obs) override {
    const sim::StepResult r = world_.Step(static_cast<sim::Action>(action));
    world_.Observation(obs);
    rl::StepResult out;
    out.reward = r.reward;
    out.cost = r.crashed ? 1.0 : 0.0;
    out.terminated = r.terminated;
    out.truncated =
        !r.terminated && (r.truncated || world_.episode_step() >= kMaxEpisodeSteps);
    out.task = static_cast<int>(world_.task());
    return out;
  }
  std::uint32_t ValidActions() const override { return world_.ValidActions(); }

 private:
  sim::World world_;
};

}  // namespace

std::vector<std::string> EnvChoices() {
  std::vector<std::string> out = {"multi_task"};
  for (int t = 0; t < sim::kTaskCount; ++t) {
    out.emplace_back(sim::TaskName(static_cast<sim::TaskId>(t)));
  }
  out.emplace_back("cartpole");
  return out;
}

bool EnvWantsNormalization(const std::string& env) { return env != "cartpole"; }

std::vector<std::unique_ptr<rl::Env>> MakeEnvs(const std::string& env, int count) {
  std::vector<std::unique_ptr<rl::Env>> out;
  if (env == "cartpole") {
    for (int i = 0; i < count; ++i) out.push_back(std::make_unique<rl::CartPole>());
    return out;
  }
  bool known = false;
  for (const std::string& c : EnvChoices()) known |= c == env;
  if (!known) {
    std::string list;
    for (const std::string& c : EnvChoices()) list += (list.empty() ? "" : ", ") + c;
    throw InputError("--env must be one of " + list + "; got \"" + env + "\"");
  }
  for (int i = 0; i < count; ++i) {
    std::string error;
    std::optional<sim::World> world = sim::World::Create(env, std::nullopt, &error);
    if (!world) throw InputError("--env " + env + ": " + error);
    out.push_back(std::make_unique<SimEnv>(std::move(*world)));
  }
  return out;
}

const rulebase::Schema& HighwaySchema() {
  static const rulebase::Schema kSchema = [] {
    std::vector<std::string> actions;
    for (int a = 0; a < sim::kActionCount; ++a) {
      actions.emplace_back(sim::ActionRuleName(static_cast<sim::Action>(a)));
    }
    std::vector<rulebase::FlatFeature> flat;
    for (const sim::Feature& f : sim::FeatureSchema()) {
      flat.push_back({.name = f.name, .group = f.group,
                      .type = f.is_bool ? rulebase::FeatureType::kBool
                                        : rulebase::FeatureType::kReal,
                      .lo = f.lo, .hi = f.hi, .unit = f.unit, .doc = f.doc});
    }
    std::string error;
    std::optional<rulebase::Schema> s =
        rulebase::Schema::FromFlat("highway", actions, flat, &error);
    if (!s) throw std::logic_error("the simulator's feature schema is malformed: " + error);
    for (const sim::ObservationInvariant& si : sim::ObservationInvariants()) {
      rulebase::Invariant inv;
      const std::optional<rulebase::InvariantKind> kind = rulebase::InvariantKindFromName(si.kind);
      const bool known = kind.has_value();
      if (known) inv.kind = *kind;
      inv.row = si.row;
      inv.fields = si.fields;
      inv.features = si.features;
      inv.tolerance = si.tolerance;
      inv.radius = si.radius;
      if (!known || !s->AddInvariant(std::move(inv), &error)) {
        throw std::logic_error("the simulator's invariant \"" + si.kind + "\" is malformed: " +
                               error);
      }
    }
    return *s;
  }();
  return kSchema;
}

std::string TaskName(const std::string& env, int task) {
  if (env == "cartpole") return "cartpole";
  if (task < 0 || task >= sim::kTaskCount) return "task" + std::to_string(task);
  return std::string(sim::TaskName(static_cast<sim::TaskId>(task)));
}

}  // namespace rbs::loop
