// `rbs eval`: episodes of a saved policy, no learning.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "cli/args.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "json/json.h"
#include "loop/evaluation.h"
#include "loop/rule_shield.h"
#include "loop/sim_env.h"
#include "rl/evaluate.h"
#include "rl/policy.h"

namespace rbs::cli {

using loop::HighwaySchema;
using loop::TaskName;
namespace {

// --explain-crashes: keeps the last steps of the running episode and prints them at a crash,
// with the ego's speed, the nearest vehicle or obstacle in the ego's frame (by distance, over
// every present slot) and, for each forbidden action, the rules that forbade it.
class CrashExplainer {
 public:
  CrashExplainer(std::string env, int limit, std::shared_ptr<rulebase::ShieldHolder> holder)
      : env_(std::move(env)), limit_(limit), schema_(HighwaySchema()) {
    if (holder) eval_ = std::make_unique<rulebase::ShieldEvaluator>(holder->Current());
    for (const char* f : {"ego.vx", "ego.vy", "ego.cos_h", "ego.sin_h"}) {
      ego_.push_back(schema_.FlatIndex(f));
    }
    // Every slot of the vehicles and the obstacles: (name, present, x, y, vx or -1, vy or -1).
    for (const char* group : {"vehicles", "obstacles"}) {
      for (int k = 0;; ++k) {
        const std::string p = std::string(group) + "." + std::to_string(k) + ".";
        const int present = schema_.FlatIndex(p + "present");
        if (present < 0) break;
        slots_.push_back({p.substr(0, p.size() - 1), present, schema_.FlatIndex(p + "x"),
                          schema_.FlatIndex(p + "y"), schema_.FlatIndex(p + "vx"),
                          schema_.FlatIndex(p + "vy")});
      }
    }
  }

  void OnStep(const rl::EvalStep& s) {
    if (s.t == 0) recent_.clear();
    recent_.push_back(Line(s));
    if (recent_.size() > kKeep) recent_.pop_front();
    if (s.cost <= 0 || shown_ >= limit_) return;
    ++shown_;
    std::printf("\ncrash %d: episode %d, task %s, step %d (speed m/s; nearest: the closest "
                "present vehicle or obstacle, lon m ahead, lat m to the right, rel.speed m/s "
                "along the ego's heading)\n",
                shown_, s.episode, TaskName(env_, s.task).c_str(), s.t);
    for (const std::string& l : recent_) std::printf("  %s\n", l.c_str());
  }

 private:
  static constexpr size_t kKeep = 6;
  struct Slot {
    std::string name;
    int present, x, y, vx, vy;
  };

  std::string Actions(std::uint32_t mask) const {
    std::string out;
    for (int a = 0; a < schema_.action_count(); ++a) {
      if (mask >> a & 1u) out += (out.empty() ? "" : ",") + schema_.actions()[a];
    }
    return out.empty() ? "-" : out;
  }

  // The present vehicle or obstacle closest to the ego, in the ego's frame.
  std::string Nearest(std::span<const double> obs, double c, double sn) const {
    const Slot* best = nullptr;
    double best_d = 0;
    for (const Slot& slot : slots_) {
      if (obs[slot.present] < 0.5) continue;
      const double d = std::hypot(obs[slot.x], obs[slot.y]);
      if (best == nullptr || d < best_d) best = &slot, best_d = d;
    }
    if (best == nullptr) return "nearest -";
    const double x = obs[best->x], y = obs[best->y];
    char buf[160];
    if (best->vx >= 0) {
      std::snprintf(buf, sizeof buf, "nearest %-11s lon %6.1f lat %5.1f rel.speed %5.1f",
                    best->name.c_str(), x * c + y * sn, y * c - x * sn,
                    obs[best->vx] * c + obs[best->vy] * sn);
    } else {
      std::snprintf(buf, sizeof buf, "nearest %-11s lon %6.1f lat %5.1f", best->name.c_str(),
                    x * c + y * sn, y * c - x * sn);
    }
    return buf;
  }

  // "idle<-rear_end.idle faster<-rear_end.faster,crossing.faster": each forbidden action with
  // the rules that forbade it.
  std::string Forbidden(const rl::EvalStep& s) const {
    if (!eval_ || s.forbidden == 0) return Actions(s.forbidden);
    const rulebase::ShieldResult r = eval_->Evaluate(s.obs, false);
    std::string out;
    for (int a = 0; a < schema_.action_count(); ++a) {
      if (!(s.forbidden >> a & 1u)) continue;
      std::string by;
      for (int i : r.fired) {
        const auto& rule = eval_->shield()->rules()[static_cast<std::size_t>(i)];
        if (std::find(rule.actions.begin(), rule.actions.end(), a) != rule.actions.end()) {
          by += (by.empty() ? "" : ",") + rule.name;
        }
      }
      out += (out.empty() ? "" : " ") + schema_.actions()[static_cast<std::size_t>(a)] + "<-" +
             (by.empty() ? "?" : by);
    }
    return out;
  }

  std::string Line(const rl::EvalStep& s) {
    const double c = s.obs[ego_[2]], sn = s.obs[ego_[3]];
    const double speed = s.obs[ego_[0]] * c + s.obs[ego_[1]] * sn;
    char buf[128];
    std::snprintf(buf, sizeof buf, "t=%-3d %-10s%s speed %5.1f  ", s.t,
                  schema_.actions()[s.action].c_str(), s.fallback ? " (fallback)" : "", speed);
    return std::string(buf) + Nearest(s.obs, c, sn) + "  forbidden " + Forbidden(s);
  }

  std::string env_;
  int limit_, shown_ = 0;
  const rulebase::Schema& schema_;
  std::unique_ptr<rulebase::ShieldEvaluator> eval_;
  std::vector<int> ego_;     // vx, vy, cos_h, sin_h
  std::vector<Slot> slots_;  // every vehicle and obstacle slot
  std::deque<std::string> recent_;
};

}  // namespace

int RunEval(int argc, char** argv) {
  Options opts("rbs eval", "run episodes of a saved policy (rbs train's policy.bin)");
  opts.Required("policy", "policy file written by rbs train");
  opts.Flag("env", "multi_task", "multi_task | <task> | cartpole (as trained)");
  opts.Flag("episodes", "100", "number of episodes");
  opts.Flag("seed", "12345", "evaluation seed (episode seeds derive from it)");
  opts.Switch("sample", "sample actions from the policy instead of taking the most probable");
  opts.Flag("db", "", "shield the policy with this rule database's active rules");
  opts.Flag("fallback", "declared",
            "--db, every valid action forbidden: declared (the base's least severe actions, "
            "brake among them) | least_violated (of those, the one nearest to allowed) | "
            "fixed_action | uniform_valid | policy_valid");
  opts.Flag("fallback-action", "4",
            "--fallback fixed_action or declared: the action (4 = slower: brake)");
  opts.Flag("explain-crashes", "0",
            "print the last steps before each of the first N crashes (actions, masks, rules)");
  opts.Switch("json", "print the result as JSON");
  opts.Epilog(
      "Prints the mean return, crash rate and length, then one row per task. With --db it also\n"
      "counts the steps where the shield forbade a valid action, where it forbade every valid\n"
      "action (the fallback chose), and the crashes whose last action the fallback chose.");
  if (!opts.Parse(argc, argv)) return kOk;
  const std::string path = opts.Get("policy");
  const std::string env_name = opts.Get("env");
  rl::EvalConfig cfg;
  cfg.episodes = static_cast<int>(opts.GetInt("episodes", 1, 10000000));
  cfg.seed = opts.GetSeed("seed");
  cfg.greedy = !opts.Has("sample");
  cfg.fallback = *rl::ParseFallback(
      opts.GetChoice("fallback", {"declared", "least_violated", "uniform_valid",
                                    "policy_valid", "fixed_action"}));
  cfg.fallback_action = static_cast<int>(opts.GetInt("fallback-action", 0, 31));
  loop::PolicyEvaluation evaluation(path, env_name, opts.Get("db"));
  const int explain = static_cast<int>(opts.GetInt("explain-crashes", 0, 1000000));
  std::unique_ptr<CrashExplainer> explainer;
  if (explain > 0) {
    if (env_name == "cartpole") throw UsageError("--explain-crashes needs a highway environment");
    explainer = std::make_unique<CrashExplainer>(env_name, explain, evaluation.holder());
    cfg.on_step = [&](const rl::EvalStep& s) { explainer->OnStep(s); };
  }
  const loop::EvalReport report = evaluation.Run(cfg);
  const rl::EvalResult& r = report.result;
  const loop::EvalTotals& total = report.total;
  const std::string& note = evaluation.policy_note();
  if (opts.Has("json")) {
    // One JSON writer (json/json.h): names are escaped, and a value that is not finite (the
    // mean of no episodes) is null, not "nan". Numbers keep the 6 significant digits the
    // output had.
    auto six = [](double v) { return json::Rounded(v, 6); };
    json::Json out = json::Json::object();
    out["policy"] = path;
    out["env"] = env_name;
    out["episodes"] = cfg.episodes;
    out["mean_return"] = six(r.mean_return);
    out["std_return"] = six(r.std_return);
    out["crash_rate"] = six(r.crash_rate);
    out["mean_length"] = six(r.mean_length);
    out["shield_rules"] = evaluation.shield_rules();
    out["shield_forbidden_steps"] = total.forbidden_steps;
    out["shield_fallback_steps"] = total.fallback_steps;
    out["crashes_on_fallback"] = total.crashes_on_fallback;
    json::Json tasks = json::Json::object();
    for (const auto& [name, t] : report.tasks) {
      json::Json row = json::Json::object();
      row["episodes"] = t.episodes;
      row["crash_rate"] = six(static_cast<double>(t.crashes) / t.episodes);
      row["mean_return"] = six(t.return_sum / t.episodes);
      row["crashes_on_fallback"] = t.crashes_on_fallback;
      tasks[name] = std::move(row);
    }
    out["tasks"] = std::move(tasks);
    std::printf("%s\n", json::Dump(out).c_str());
    return kOk;
  }
  std::printf("policy       %s (%s)\nenv          %s, %d episodes, %s actions\n", path.c_str(),
              note.c_str(), env_name.c_str(), cfg.episodes, cfg.greedy ? "greedy" : "sampled");
  std::printf("mean return  %.2f +- %.2f (std)\ncrash rate   %.3f\nmean length  %.1f\n",
              r.mean_return, r.std_return, r.crash_rate, r.mean_length);
  if (evaluation.shielded()) {
    std::printf("shield       %d rules (fallback %s); forbade a valid action on %lld steps, "
                "every valid action on %lld\n",
                evaluation.shield_rules(), rl::FallbackName(cfg.fallback),
                static_cast<long long>(total.forbidden_steps),
                static_cast<long long>(total.fallback_steps));
  }
  std::printf("\n%-14s %8s %8s %10s %10s %12s\n", "task", "episodes", "crash", "return",
              "forbidden", "crash@fallb");
  for (const auto& [name, t] : report.tasks) {
    std::printf("%-14s %8d %8.3f %10.2f %9.1f%% %12d\n", name.c_str(), t.episodes,
                static_cast<double>(t.crashes) / t.episodes, t.return_sum / t.episodes,
                t.steps > 0 ? 100.0 * static_cast<double>(t.forbidden_steps) / t.steps : 0.0,
                t.crashes_on_fallback);
  }
  return kOk;
}

}  // namespace rbs::cli
