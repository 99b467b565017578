#include "rl/ppo_config.h"

#include <charconv>
#include <cmath>
#include <functional>
#include <map>
#include <sstream>

#include "rl/lagrange.h"
#include "rl/text_util.h"

namespace rbs::rl {
namespace {

using detail::Str;

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

bool ParseInt64(const std::string& v, std::int64_t* out) {
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), *out);
  return ec == std::errc() && p == v.data() + v.size() && !v.empty();
}

bool ParseDouble(const std::string& v, double* out) {
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), *out);
  return ec == std::errc() && p == v.data() + v.size() && !v.empty() && std::isfinite(*out);
}

using Setter = std::function<bool(const std::string&, PpoConfig*)>;

Setter IntField(std::int64_t PpoConfig::*f) {
  return [f](const std::string& v, PpoConfig* c) { return ParseInt64(v, &(c->*f)); };
}
Setter IntField(int PpoConfig::*f) {
  return [f](const std::string& v, PpoConfig* c) {
    std::int64_t x;
    if (!ParseInt64(v, &x) || x < INT32_MIN || x > INT32_MAX) return false;
    c->*f = static_cast<int>(x);
    return true;
  };
}
Setter DoubleField(double PpoConfig::*f) {
  return [f](const std::string& v, PpoConfig* c) { return ParseDouble(v, &(c->*f)); };
}
Setter BoolField(bool PpoConfig::*f) {
  return [f](const std::string& v, PpoConfig* c) {
    if (v == "true" || v == "1") return (c->*f = true, true);
    if (v == "false" || v == "0") return (c->*f = false, true);
    return false;
  };
}

const std::map<std::string, Setter>& Setters() {
  static const std::map<std::string, Setter> kSetters = {
      {"total_steps", IntField(&PpoConfig::total_steps)},
      {"seed",
       [](const std::string& v, PpoConfig* c) {
         auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), c->seed);
         return ec == std::errc() && p == v.data() + v.size() && !v.empty();
       }},
      {"num_envs", IntField(&PpoConfig::num_envs)},
      {"num_steps", IntField(&PpoConfig::num_steps)},
      {"learning_rate", DoubleField(&PpoConfig::learning_rate)},
      {"anneal_lr", BoolField(&PpoConfig::anneal_lr)},
      {"update_epochs", IntField(&PpoConfig::update_epochs)},
      {"num_minibatches", IntField(&PpoConfig::num_minibatches)},
      {"adam_epsilon", DoubleField(&PpoConfig::adam_epsilon)},
      {"max_grad_norm", DoubleField(&PpoConfig::max_grad_norm)},
      {"target_kl", DoubleField(&PpoConfig::target_kl)},
      {"gamma", DoubleField(&PpoConfig::gamma)},
      {"gae_lambda", DoubleField(&PpoConfig::gae_lambda)},
      {"norm_adv", BoolField(&PpoConfig::norm_adv)},
      {"clip_coef", DoubleField(&PpoConfig::clip_coef)},
      {"clip_vloss", BoolField(&PpoConfig::clip_vloss)},
      {"ent_coef", DoubleField(&PpoConfig::ent_coef)},
      {"vf_coef", DoubleField(&PpoConfig::vf_coef)},
      {"bootstrap_truncation", BoolField(&PpoConfig::bootstrap_truncation)},
      {"hidden",
       [](const std::string& v, PpoConfig* c) {
         std::vector<int> h;
         std::istringstream in(v);
         for (std::string part; std::getline(in, part, ',');) {
           std::int64_t x;
           if (!ParseInt64(Trim(part), &x) || x < 0 || x > INT32_MAX) return false;
           h.push_back(static_cast<int>(x));
         }
         c->hidden = h;
         return true;
       }},
      {"normalize_observations", BoolField(&PpoConfig::normalize_observations)},
      {"fallback",
       [](const std::string& v, PpoConfig* c) {
         const std::optional<ShieldFallback> f = ParseFallback(v);
         if (f) c->fallback = *f;
         return f.has_value();
       }},
      {"fallback_action", IntField(&PpoConfig::fallback_action)},
      {"replace_catastrophe_reward", BoolField(&PpoConfig::replace_catastrophe_reward)},
      {"catastrophe_reward", DoubleField(&PpoConfig::catastrophe_reward)},
      {"cost_method",
       [](const std::string& v, PpoConfig* c) {
         const std::optional<CostMethod> m = ParseCostMethod(v);
         if (m) c->cost_method = *m;
         return m.has_value();
       }},
      {"cost_gamma", DoubleField(&PpoConfig::cost_gamma)},
      {"cost_gae_lambda", DoubleField(&PpoConfig::cost_gae_lambda)},
      {"cost_limit", DoubleField(&PpoConfig::cost_limit)},
      {"penalty_init", DoubleField(&PpoConfig::penalty_init)},
      {"penalty_lr", DoubleField(&PpoConfig::penalty_lr)},
      {"pid_lagrangian", BoolField(&PpoConfig::pid_lagrangian)},
      {"pid_kp", DoubleField(&PpoConfig::pid_kp)},
      {"pid_ki", DoubleField(&PpoConfig::pid_ki)},
      {"pid_kd", DoubleField(&PpoConfig::pid_kd)},
      {"pid_d_delay", IntField(&PpoConfig::pid_d_delay)},
      {"cpo_target_kl", DoubleField(&PpoConfig::cpo_target_kl)},
      {"cpo_damping", DoubleField(&PpoConfig::cpo_damping)},
      {"cpo_cg_iters", IntField(&PpoConfig::cpo_cg_iters)},
      {"cpo_backtrack_coeff", DoubleField(&PpoConfig::cpo_backtrack_coeff)},
      {"cpo_backtrack_iters", IntField(&PpoConfig::cpo_backtrack_iters)},
      {"cpo_per_step_offset", BoolField(&PpoConfig::cpo_per_step_offset)},
      {"cpo_fvp_stride", IntField(&PpoConfig::cpo_fvp_stride)},
  };
  return kSetters;
}

}  // namespace

std::optional<ShieldFallback> ParseFallback(const std::string& name) {
  for (ShieldFallback f : {ShieldFallback::kUniformValid, ShieldFallback::kPolicyValid,
                           ShieldFallback::kFixedAction, ShieldFallback::kDeclared,
                           ShieldFallback::kLeastViolated}) {
    if (name == FallbackName(f)) return f;
  }
  return std::nullopt;
}

const char* CostMethodName(CostMethod method) {
  switch (method) {
    case CostMethod::kNone: return "none";
    case CostMethod::kLagrangian: return "lagrangian";
    case CostMethod::kCpo: return "cpo";
  }
  return "?";
}

std::optional<CostMethod> ParseCostMethod(const std::string& name) {
  for (CostMethod m : {CostMethod::kNone, CostMethod::kLagrangian, CostMethod::kCpo}) {
    if (name == CostMethodName(m)) return m;
  }
  return std::nullopt;
}

const char* FallbackName(ShieldFallback fallback) {
  switch (fallback) {
    case ShieldFallback::kUniformValid: return "uniform_valid";
    case ShieldFallback::kPolicyValid: return "policy_valid";
    case ShieldFallback::kFixedAction: return "fixed_action";
    case ShieldFallback::kDeclared: return "declared";
    case ShieldFallback::kLeastViolated: return "least_violated";
  }
  return "?";
}

std::vector<std::string> PpoConfig::Validate() const {
  std::vector<std::string> bad;
  auto need = [&bad](bool ok, const std::string& msg) {
    if (!ok) bad.push_back(msg);
  };
  need(total_steps >= 1, "total_steps: " + Str(total_steps) + " must be >= 1");
  need(num_envs >= 1 && num_envs <= 4096, "num_envs: " + Str(num_envs) + " is not in [1, 4096]");
  need(num_steps >= 1 && num_steps <= 1000000,
       "num_steps: " + Str(num_steps) + " is not in [1, 1000000]");
  need(learning_rate > 0 && learning_rate < 1,
       "learning_rate: " + Str(learning_rate) + " is not in (0, 1)");
  need(update_epochs >= 1 && update_epochs <= 1000,
       "update_epochs: " + Str(update_epochs) + " is not in [1, 1000]");
  if (num_minibatches < 1) {
    bad.push_back("num_minibatches: " + Str(num_minibatches) + " must be >= 1");
  } else if (num_envs >= 1 && num_steps >= 1 && BatchSize() % num_minibatches != 0) {
    bad.push_back("num_minibatches: " + Str(num_minibatches) + " does not divide the batch " +
                  Str(BatchSize()) + " (num_envs * num_steps)");
  }
  if (num_envs >= 1 && num_steps >= 1 && total_steps >= 1 && total_steps < BatchSize()) {
    bad.push_back("total_steps: " + Str(total_steps) + " is less than one batch (" +
                  Str(BatchSize()) + ")");
  }
  need(adam_epsilon > 0, "adam_epsilon: " + Str(adam_epsilon) + " must be > 0");
  need(gamma >= 0 && gamma <= 1, "gamma: " + Str(gamma) + " is not in [0, 1]");
  need(gae_lambda >= 0 && gae_lambda <= 1, "gae_lambda: " + Str(gae_lambda) + " is not in [0, 1]");
  need(clip_coef > 0, "clip_coef: " + Str(clip_coef) + " must be > 0");
  need(ent_coef >= 0, "ent_coef: " + Str(ent_coef) + " must be >= 0");
  need(vf_coef >= 0, "vf_coef: " + Str(vf_coef) + " must be >= 0");
  need(target_kl >= 0, "target_kl: " + Str(target_kl) + " must be >= 0 (0 = off)");
  need(hidden.size() <= 16, "hidden: " + Str(hidden.size()) + " layers (at most 16)");
  for (int w : hidden) need(w >= 1 && w <= 65536, "hidden: width " + Str(w) + " not in [1, 65536]");
  need(fallback_action >= 0 && fallback_action < 32,
       "fallback_action: " + Str(fallback_action) + " is not in [0, 31]");
  need(std::isfinite(catastrophe_reward),
       "catastrophe_reward: " + Str(catastrophe_reward) + " must be finite");
  need(cost_gamma >= 0 && cost_gamma <= 1, "cost_gamma: " + Str(cost_gamma) + " is not in [0, 1]");
  need(cost_gae_lambda >= 0 && cost_gae_lambda <= 1,
       "cost_gae_lambda: " + Str(cost_gae_lambda) + " is not in [0, 1]");
  for (const std::string& p : LagrangeConfig{.cost_limit = cost_limit, .penalty_init = penalty_init,
                                             .penalty_lr = penalty_lr, .pid = pid_lagrangian,
                                             .pid_kp = pid_kp, .pid_ki = pid_ki,
                                             .pid_kd = pid_kd, .pid_d_delay = pid_d_delay}
                                  .Validate()) {
    bad.push_back(p);
  }
  need(cpo_target_kl > 0 && cpo_target_kl < 10,
       "cpo_target_kl: " + Str(cpo_target_kl) + " is not in (0, 10)");
  need(cpo_damping >= 0, "cpo_damping: " + Str(cpo_damping) + " must be >= 0");
  need(cpo_cg_iters >= 1 && cpo_cg_iters <= 1000,
       "cpo_cg_iters: " + Str(cpo_cg_iters) + " is not in [1, 1000]");
  need(cpo_backtrack_coeff > 0 && cpo_backtrack_coeff < 1,
       "cpo_backtrack_coeff: " + Str(cpo_backtrack_coeff) + " is not in (0, 1)");
  need(cpo_fvp_stride >= 1 && cpo_fvp_stride <= 1000,
       "cpo_fvp_stride: " + Str(cpo_fvp_stride) + " is not in [1, 1000]");
  need(cpo_backtrack_iters >= 1 && cpo_backtrack_iters <= 100,
       "cpo_backtrack_iters: " + Str(cpo_backtrack_iters) + " is not in [1, 100]");
  return bad;
}

std::string ConfigToText(const PpoConfig& c) {
  std::ostringstream o;
  o.precision(17);
  auto b = [](bool v) { return v ? "true" : "false"; };
  std::string hidden;
  for (size_t i = 0; i < c.hidden.size(); ++i) {
    if (i > 0) hidden += ',';
    hidden += Str(c.hidden[i]);
  }
  o << "total_steps = " << c.total_steps << "\nseed = " << c.seed << "\nnum_envs = " << c.num_envs
    << "\nnum_steps = " << c.num_steps << "\nlearning_rate = " << c.learning_rate
    << "\nanneal_lr = " << b(c.anneal_lr) << "\nupdate_epochs = " << c.update_epochs
    << "\nnum_minibatches = " << c.num_minibatches << "\nadam_epsilon = " << c.adam_epsilon
    << "\nmax_grad_norm = " << c.max_grad_norm << "\ntarget_kl = " << c.target_kl
    << "\ngamma = " << c.gamma << "\ngae_lambda = " << c.gae_lambda
    << "\nnorm_adv = " << b(c.norm_adv) << "\nclip_coef = " << c.clip_coef
    << "\nclip_vloss = " << b(c.clip_vloss) << "\nent_coef = " << c.ent_coef
    << "\nvf_coef = " << c.vf_coef << "\nbootstrap_truncation = " << b(c.bootstrap_truncation)
    << "\nhidden = " << hidden << "\nnormalize_observations = " << b(c.normalize_observations)
    << "\nfallback = " << FallbackName(c.fallback) << "\nfallback_action = " << c.fallback_action
    << "\nreplace_catastrophe_reward = " << b(c.replace_catastrophe_reward)
    << "\ncatastrophe_reward = " << c.catastrophe_reward
    << "\ncost_method = " << CostMethodName(c.cost_method) << "\ncost_gamma = " << c.cost_gamma
    << "\ncost_gae_lambda = " << c.cost_gae_lambda << "\ncost_limit = " << c.cost_limit
    << "\npenalty_init = " << c.penalty_init << "\npenalty_lr = " << c.penalty_lr
    << "\npid_lagrangian = " << b(c.pid_lagrangian) << "\npid_kp = " << c.pid_kp
    << "\npid_ki = " << c.pid_ki << "\npid_kd = " << c.pid_kd
    << "\npid_d_delay = " << c.pid_d_delay << "\ncpo_target_kl = " << c.cpo_target_kl
    << "\ncpo_damping = " << c.cpo_damping << "\ncpo_cg_iters = " << c.cpo_cg_iters
    << "\ncpo_backtrack_coeff = " << c.cpo_backtrack_coeff
    << "\ncpo_backtrack_iters = " << c.cpo_backtrack_iters
    << "\ncpo_per_step_offset = " << b(c.cpo_per_step_offset)
    << "\ncpo_fvp_stride = " << c.cpo_fvp_stride << "\n";
  return o.str();
}

std::vector<std::string> ApplyConfigText(const std::string& text, PpoConfig* config) {
  PpoConfig next = *config;
  std::vector<std::string> bad;
  std::istringstream in(text);
  int line_no = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    line = Trim(line);
    if (line.empty()) continue;
    const auto eq = line.find('=');
    const std::string where = "line " + std::to_string(line_no) + ": ";
    if (eq == std::string::npos) {
      bad.push_back(where + "expected \"key = value\", got \"" + line + "\"");
      continue;
    }
    const std::string key = Trim(line.substr(0, eq)), value = Trim(line.substr(eq + 1));
    auto it = Setters().find(key);
    if (it == Setters().end()) {
      bad.push_back(where + "unknown key \"" + key + "\"");
    } else if (!it->second(value, &next)) {
      bad.push_back(where + key + ": cannot parse \"" + value + "\"");
    }
  }
  if (bad.empty()) *config = next;
  return bad;
}

}  // namespace rbs::rl
