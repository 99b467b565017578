#include "cli/train_output.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <sstream>

#include "loop/data.h"

namespace rbs::cli {

using loop::MultiSummary;
using loop::TrainProgress;
using loop::TrainSummary;

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, s / 60 % 60);
  } else if (s >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", s);
  }
  return buf;
}

ProgressLine::ProgressLine() : tty_(isatty(STDERR_FILENO) == 1) {}

void ProgressLine::operator()(const TrainProgress& p) {
  if (p.agents > 1) {
    Multi(p);
  } else {
    Single(p);
  }
}

void ProgressLine::Single(const TrainProgress& p) {
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  const double pct = 100.0 * static_cast<double>(p.steps) / static_cast<double>(p.total_steps);
  if (!p.last && (tty_ ? since < 0.25 : pct < next_percent_)) return;
  last_draw_ = now;
  next_percent_ = std::floor(pct / 10.0) * 10.0 + 10.0;
  const double rate = p.steps_per_second;
  const double eta = rate > 0 ? static_cast<double>(p.total_steps - p.steps) / rate : -1;
  std::fprintf(stderr,
               "%ssteps %lld/%lld (%.0f%%)  %.0f steps/s  ETA %s  episodes %lld  "
               "crash rate %.3f (last %d)  rules %d%s%s",
               tty_ ? "\r\033[K" : "", static_cast<long long>(p.steps),
               static_cast<long long>(p.total_steps), pct, rate, FormatDuration(eta).c_str(),
               static_cast<long long>(p.episodes), p.crash_rate, p.window, p.rules,
               p.refused > 0 ? ("  refused " + std::to_string(p.refused)).c_str() : "",
               tty_ ? "" : "\n");
  if (tty_ && p.last) std::fputc('\n', stderr);
  std::fflush(stderr);
}

void ProgressLine::Multi(const TrainProgress& p) {
  const double pct = 100.0 * static_cast<double>(p.steps) / static_cast<double>(p.total_steps);
  if ((!p.last && !tty_ && pct < next_percent_) || p.steps == printed_) {
    if (tty_ && p.last) std::fputc('\n', stderr);
    return;
  }
  printed_ = p.steps;
  next_percent_ = std::floor(pct / 10.0) * 10.0 + 10.0;
  const double rate = p.steps_per_second;
  std::fprintf(
      stderr,
      "%s%d agents (%s)  steps %lld/%lld (%.0f%%)  %.0f steps/s  ETA %s  episodes "
      "%lld  catastrophes %lld  rules %d%s",
      tty_ ? "\r\033[K" : "", p.agents, p.shield_mode.c_str(), static_cast<long long>(p.steps),
      static_cast<long long>(p.total_steps), pct, rate,
      FormatDuration(rate > 0 ? static_cast<double>(p.total_steps - p.steps) / rate : -1).c_str(),
      static_cast<long long>(p.episodes), static_cast<long long>(p.catastrophes), p.rules,
      tty_ ? "" : "\n");
  if (tty_ && p.last) std::fputc('\n', stderr);
  std::fflush(stderr);
}

std::string FindLibrary(const std::string& flag) {
  return flag.empty() ? loop::FindDataFile("rules/highway.rules") : flag;
}

std::string FormatMultiSummary(const MultiSummary& m) {
  std::ostringstream o;
  char line[256];
  const TrainSummary& first = m.agents.front();
  o << "summary: " << m.agents.size() << " agents, " << first.algo << " on " << first.env
    << ", shield " << m.mode << ", seeds " << first.seed << ".." << m.agents.back().seed << ", "
    << FormatDuration(m.seconds) << "\n";
  std::snprintf(line, sizeof line, "  %-6s %6s %9s %9s %12s %12s %7s\n", "agent", "seed",
                "episodes", "crashes", "crash, last", "mean return", "rules");
  o << line;
  std::int64_t episodes = 0, crashes = 0;
  double returns = 0;
  for (size_t k = 0; k < m.agents.size(); ++k) {
    const TrainSummary& a = m.agents[k];
    std::snprintf(line, sizeof line, "  %-6zu %6llu %9lld %9lld %12.3f %12.2f %7d\n", k,
                  static_cast<unsigned long long>(a.seed), static_cast<long long>(a.episodes),
                  static_cast<long long>(a.catastrophes), a.last_fifth_crash_rate, a.mean_return,
                  a.active_rules);
    o << line;
    episodes += a.episodes;
    crashes += a.catastrophes;
    returns += a.mean_return;
  }
  std::snprintf(line, sizeof line,
                "  total: %lld episodes, %lld catastrophes (%.3f of episodes), sum of mean "
                "returns %.2f\n",
                static_cast<long long>(episodes), static_cast<long long>(crashes),
                episodes > 0 ? static_cast<double>(crashes) / static_cast<double>(episodes) : 0.0,
                returns);
  o << line;
  if (m.mode == "shared") {
    o << "  shared rule base: " << m.rules_in_shared_base << " rules, " << first.db_path << "\n";
  }
  o << "  files: " << first.out_dir.substr(0, first.out_dir.rfind('/'))
    << "/{agents.csv,agent-<k>/...}\n";
  return o.str();
}

std::string FormatSummary(const TrainSummary& s) {
  std::ostringstream o;
  char line[256];
  auto row = [&](const char* key, const std::string& value) {
    std::snprintf(line, sizeof line, "  %-24s %s\n", key, value.c_str());
    o << line;
  };
  auto f = [](const char* fmt, auto... v) {
    char buf[160];
    std::snprintf(buf, sizeof buf, fmt, v...);
    return std::string(buf);
  };
  o << "summary: " << s.algo << " on " << s.env << ", seed " << s.seed << "\n";
  row("steps", f("%lld in %s (%.0f steps/s)", static_cast<long long>(s.steps),
                 FormatDuration(s.seconds).c_str(), s.steps_per_second));
  row("time shares", f("env %.0f%%, policy %.0f%%, shield %.1f%%, analyst %.1f%%, update %.0f%%",
                       100 * s.env_share, 100 * s.policy_share, 100 * s.shield_share,
                       100 * s.mae_share, 100 * s.update_share));
  row("episodes", f("%lld (%lld ended in a catastrophe)", static_cast<long long>(s.episodes),
                    static_cast<long long>(s.catastrophes)));
  row("crash rate, first fifth", f("%.3f over %d episodes", s.first_fifth_crash_rate,
                                   s.first_fifth_episodes));
  row("crash rate, last fifth", f("%.3f over %d episodes", s.last_fifth_crash_rate,
                                  s.last_fifth_episodes));
  row("mean return", f("%.2f (first fifth %.2f, last fifth %.2f, last 100 episodes %.2f)",
                       s.mean_return, s.first_fifth_return, s.last_fifth_return,
                       s.last100_return));
  if (s.algorithm == loop::Algorithm::kPpoRs) {
    row("rules", f("%d active; %d accepted (%d of them forced past a review verdict), "
                   "%d not accepted", s.active_rules, s.rules_accepted, s.rules_forced,
                   s.rules_rejected));
    row("incidents", f("%d, %d not explained by the analyst's rules", s.incidents,
                       s.incidents_unexplained));
    for (const auto& [cls, n] : s.accepted_by_class) row("  accepted", f("%d %s", n, cls.c_str()));
    for (const auto& [cls, n] : s.rejected_by_class) row("  rejected", f("%d %s", n, cls.c_str()));
    row("shield", f("forbade a valid action on %lld steps; all valid forbidden on %lld",
                    static_cast<long long>(s.shield_interventions),
                    static_cast<long long>(s.shield_fallbacks)));
    row("  refused", f("%lld steps with an observation the shield could not judge (every action "
                       "forbidden, the fallback acted)%s%s",
                       static_cast<long long>(s.shield_refused),
                       s.first_refusal.empty() ? "" : "; first: ", s.first_refusal.c_str()));
    for (const auto& [rule, n] : s.block_counts) {
      row("  fired", f("%lld %s", static_cast<long long>(n), rule.c_str()));
    }
    if (s.leak) o << loop::LeakTableText(*s.leak, s.seconds);
    if (s.deadlock_entry) o << "  " << loop::DeadlockEntryStatsText(*s.deadlock_entry, s.seconds);
  }
  row("files", s.out_dir + "/{episodes.csv,progress.csv,config.txt,run.txt,policy.bin" +
                   (s.mae_log ? ",mae.log}" : "}"));
  if (!s.db_path.empty()) row("rule database", s.db_path);
  if (!s.audit_path.empty()) row("audit", s.audit_path);
  for (const std::string& n : s.notes) o << "note: " << n << "\n";
  return o.str();
}

}  // namespace rbs::cli
