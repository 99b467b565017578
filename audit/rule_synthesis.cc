#include "audit/rule_synthesis.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <limits>
#include <span>
#include <stdexcept>

#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"

namespace rbs::audit {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The vocabulary as rule text; the C++ geometry below computes exactly these expressions.
constexpr const char* kPrelude = R"(# The synth analyst's vocabulary (audit/rule_synthesis.h).
const CAR_LEN = 5         # m, bumper-to-bumper correction of two vehicles
const OBSTACLE_REACH = 3.5  # m, half a car length plus half the 2 m obstacle
const LANE_W = 4          # m
const RHO = 1             # s, response time: one policy step
const BRAKE = 5           # m/s^2
def lon(v) = v.x * ego.cos_h + v.y * ego.sin_h
def lat(v) = v.y * ego.cos_h - v.x * ego.sin_h
def ego_speed = ego.vx * ego.cos_h + ego.vy * ego.sin_h
def rel_speed(v) = v.vx * ego.cos_h + v.vy * ego.sin_h
def speed_of(v) = ego_speed + rel_speed(v)
def heading_dot(v) = v.cos_h * ego.cos_h + v.sin_h * ego.sin_h
def same_dir(v) = heading_dot(v) > 0.7
def oncoming(v) = heading_dot(v) < -0.7
def crossing(v) = heading_dot(v) >= -0.7 and heading_dot(v) <= 0.7
def same_lane(v) = abs(lat(v)) < LANE_W / 2
def left_lane(v) = -3 * LANE_W / 2 < lat(v) and lat(v) <= -LANE_W / 2
def right_lane(v) = LANE_W / 2 <= lat(v) and lat(v) < 3 * LANE_W / 2
def ahead(v) = lon(v) > 0
def behind(v) = lon(v) <= 0
def gap(v) = abs(lon(v)) - CAR_LEN
def obstacle_gap(o) = abs(lon(o)) - OBSTACLE_REACH
def closing_ahead(v) = -rel_speed(v)
def closing_behind(v) = rel_speed(v)
def stop(u) = max(u, 0)^2 / (2 * BRAKE)
def margin_ahead(v) = gap(v) + stop(speed_of(v)) - ego_speed * RHO - stop(ego_speed)
def margin_behind(v) = gap(v) + stop(ego_speed) - speed_of(v) * RHO - stop(speed_of(v))
def obstacle_margin(o) = obstacle_gap(o) - ego_speed * RHO - stop(ego_speed)
)";

constexpr double kCarLen = 5, kObstacleReach = 3.5, kLaneW = 4, kRho = 1, kBrake = 5;

enum Term { kGap, kClosing, kTtc, kMargin, kSpeed, kTermCount };
constexpr std::array<const char*, kTermCount> kTermNames = {"gap", "closing", "ttc", "margin",
                                                            "speed"};
// Danger above the threshold (">") or below it ("<"), and the cap on the threshold.
constexpr std::array<bool, kTermCount> kAbove = {false, true, false, false, true};
constexpr std::array<double, kTermCount> kCap = {50, 0, 8, 40, 0};

enum Band { kSameLane, kLeftLane, kRightLane, kNoBand };
enum Dir { kSameDir, kOncoming, kCrossing, kAnyDir };
constexpr std::array<const char*, 3> kBandNames = {"same_lane", "left_lane", "right_lane"};
constexpr std::array<const char*, 3> kDirNames = {"same_dir", "oncoming", "crossing"};

struct Layout {
  int ego_vx, ego_vy, ego_cos, ego_sin;
  int vehicle_slots = 0;
  std::vector<std::array<int, 7>> vehicles;  // present, x, y, vx, vy, cos_h, sin_h
  std::vector<std::array<int, 3>> obstacles;  // present, x, y
  int lane_left = -1, lane_right = -1;
  std::vector<std::pair<std::string, int>> tasks;  // task_* scalars and their offsets
};

std::optional<Layout> MakeLayout(const rulebase::Schema& schema, std::string* missing) {
  Layout l;
  auto flat = [&](const std::string& name) {
    const int i = schema.FlatIndex(name);
    if (i < 0 && missing->empty()) *missing = "the schema has no feature " + name;
    return i;
  };
  l.ego_vx = flat("ego.vx");
  l.ego_vy = flat("ego.vy");
  l.ego_cos = flat("ego.cos_h");
  l.ego_sin = flat("ego.sin_h");
  flat("ego.x");
  const int vrow = schema.RowIndex("vehicles");
  if (vrow < 0) {
    *missing = "the schema has no group vehicles";
    return std::nullopt;
  }
  const int slots = schema.rows()[vrow].slots;
  for (int s = 0; s < slots; ++s) {
    const std::string p = "vehicles." + std::to_string(s) + ".";
    l.vehicles.push_back({flat(p + "present"), flat(p + "x"), flat(p + "y"), flat(p + "vx"),
                          flat(p + "vy"), flat(p + "cos_h"), flat(p + "sin_h")});
  }
  const int orow = schema.RowIndex("obstacles");
  if (orow >= 0) {
    for (int s = 0; s < schema.rows()[orow].slots; ++s) {
      const std::string p = "obstacles." + std::to_string(s) + ".";
      l.obstacles.push_back({flat(p + "present"), flat(p + "x"), flat(p + "y")});
    }
  }
  l.lane_left = schema.FlatIndex("lane_left_exists");
  l.lane_right = schema.FlatIndex("lane_right_exists");
  for (const auto& f : schema.flat()) {
    if (f.name.rfind("task_", 0) == 0 && f.type == rulebase::FeatureType::kBool) {
      l.tasks.emplace_back(f.name, schema.FlatIndex(f.name));
    }
  }
  if (!missing->empty()) return std::nullopt;
  return l;
}

// One present slot in the ego frame (the prelude's defs, in doubles).
struct Slot {
  bool obstacle = false;
  int index = 0;
  Band band = kNoBand;
  bool ahead = false;
  Dir dir = kAnyDir;
  std::array<double, kTermCount> term{};
  double gap = 0, closing = 0;  // for the ttc product form
};

double Stop(double u) { return std::max(u, 0.0) * std::max(u, 0.0) / (2 * kBrake); }

Band BandOf(double lat) {
  if (std::abs(lat) < kLaneW / 2) return kSameLane;
  if (-3 * kLaneW / 2 < lat && lat <= -kLaneW / 2) return kLeftLane;
  if (kLaneW / 2 <= lat && lat < 3 * kLaneW / 2) return kRightLane;
  return kNoBand;
}

// The present slots of `obs` (vehicles, then obstacles).
void Slots(const Layout& l, std::span<const double> obs, std::vector<Slot>* out) {
  out->clear();
  const double c = obs[l.ego_cos], s = obs[l.ego_sin];
  const double ego_speed = obs[l.ego_vx] * c + obs[l.ego_vy] * s;
  for (size_t k = 0; k < l.vehicles.size(); ++k) {
    const auto& f = l.vehicles[k];
    if (obs[f[0]] < 0.5) continue;
    Slot sl;
    sl.index = static_cast<int>(k);
    const double lon = obs[f[1]] * c + obs[f[2]] * s;
    const double lat = obs[f[2]] * c - obs[f[1]] * s;
    const double rel = obs[f[3]] * c + obs[f[4]] * s;
    const double hd = obs[f[5]] * c + obs[f[6]] * s;
    const double speed_of = ego_speed + rel;
    sl.band = BandOf(lat);
    sl.ahead = lon > 0;
    sl.dir = hd > 0.7 ? kSameDir : hd < -0.7 ? kOncoming : kCrossing;
    sl.gap = std::abs(lon) - kCarLen;
    sl.closing = sl.ahead ? -rel : rel;
    sl.term[kGap] = sl.gap;
    sl.term[kClosing] = sl.closing;
    sl.term[kTtc] = sl.closing > 0 ? sl.gap / sl.closing : kInf;
    sl.term[kMargin] = sl.ahead ? sl.gap + Stop(speed_of) - ego_speed * kRho - Stop(ego_speed)
                                : sl.gap + Stop(ego_speed) - speed_of * kRho - Stop(speed_of);
    sl.term[kSpeed] = ego_speed;
    out->push_back(sl);
  }
  for (size_t k = 0; k < l.obstacles.size(); ++k) {
    const auto& f = l.obstacles[k];
    if (obs[f[0]] < 0.5) continue;
    Slot sl;
    sl.obstacle = true;
    sl.index = static_cast<int>(k);
    const double lon = obs[f[1]] * c + obs[f[2]] * s;
    const double lat = obs[f[2]] * c - obs[f[1]] * s;
    sl.band = BandOf(lat);
    sl.ahead = lon > 0;
    sl.gap = std::abs(lon) - kObstacleReach;
    sl.closing = ego_speed;
    sl.term[kGap] = sl.gap;
    sl.term[kClosing] = kInf;  // no closing term for obstacles (speed says the same)
    sl.term[kTtc] = ego_speed > 0 ? sl.gap / ego_speed : kInf;
    sl.term[kMargin] = sl.gap - ego_speed * kRho - Stop(ego_speed);
    sl.term[kSpeed] = ego_speed;
    if (!sl.ahead) sl.term[kTtc] = sl.term[kMargin] = kInf;  // static: only ahead matters
    out->push_back(sl);
  }
}

// A culprit context: which slots the rule's quantifier body selects.
struct Context {
  bool obstacle = false;
  Band band = kNoBand;
  bool ahead = true;
  Dir dir = kAnyDir;
  int task = -1;  // index into Layout::tasks, -1: any task
  bool operator==(const Context&) const = default;
  bool Matches(const Slot& s) const {
    return s.obstacle == obstacle && s.band == band && s.ahead == ahead &&
           (dir == kAnyDir || s.dir == dir);
  }
  int Conjuncts() const { return (dir != kAnyDir) + (task >= 0); }
};

struct Candidate {
  Context ctx;
  Term term = kGap;
  int context_index = 0;
  bool at_boundary = false;  // the threshold equals the safe boundary (exactly confirmed)
  double value = 0;      // at o_t, the culprit slot
  int culprit = 0;       // slot index
  double threshold = 0;  // once feasible
  int same_class = 0, known = 0;
};

std::string FormatNumber(double x, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, x);
  std::string s = buf;
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  if (s == "-0") s = "0";
  return s;
}

// The decimal with the fewest digits (two at least) strictly between the mistake's value and
// the safe boundary, on the safe side; `strict`: the threshold may equal the boundary (the
// comparison is strict), else a relative 1e-6 is kept from it (for float round-off of the log).
// nullopt when the two are too close.
std::optional<double> PickThreshold(double value, double boundary, bool above, bool strict) {
  const double eps_b = strict ? 0.0 : 1e-6 * std::max(1.0, std::abs(boundary));
  const double eps_v = 1e-6 * std::max(1.0, std::abs(value));
  for (int d = 2; d <= 6; ++d) {
    const double scale = std::pow(10.0, d);
    const double t = above ? std::ceil((boundary + eps_b) * scale) / scale
                           : std::floor((boundary - eps_b) * scale) / scale;
    const double parsed = std::strtod(FormatNumber(t, d).c_str(), nullptr);
    if (above ? parsed < value - eps_v : parsed > value + eps_v) return parsed;
  }
  return std::nullopt;
}

bool Fires(const Candidate& c, const Layout& l, std::span<const double> obs,
           std::vector<Slot>* scratch) {
  if (c.ctx.task >= 0 && obs[l.tasks[c.ctx.task].second] < 0.5) return false;
  Slots(l, obs, scratch);
  for (const Slot& s : *scratch) {
    if (!c.ctx.Matches(s)) continue;
    if (c.term == kTtc) {
      if (s.closing > 0 && s.gap < c.threshold * s.closing) return true;
    } else if (kAbove[c.term] ? s.term[c.term] > c.threshold : s.term[c.term] < c.threshold) {
      return true;
    }
  }
  return false;
}

std::string ClassOf(const Context& c, const std::string& action) {
  if (c.obstacle) return "obstacle";
  if (c.dir == kOncoming || c.dir == kCrossing) return "oncoming";
  if ((action == "lane_left" || action == "lane_right") && c.band != kSameLane) {
    return "unsafe_lane_change";
  }
  if (!c.ahead) return "braking_rear_end";
  return "rear_end";
}

std::string TermText(const Candidate& c) {
  const std::string t = FormatNumber(c.threshold, 6);
  const std::string closing = c.ctx.ahead ? "closing_ahead(v)" : "closing_behind(v)";
  switch (c.term) {
    case kGap:
      return (c.ctx.obstacle ? "obstacle_gap(o)" : "gap(v)") + std::string(" < ") + t;
    case kClosing: return closing + " > " + t;
    case kTtc:
      if (c.ctx.obstacle) return "ego_speed > 0 and obstacle_gap(o) < " + t + " * ego_speed";
      return closing + " > 0 and gap(v) < " + t + " * " + closing;
    case kMargin:
      if (c.ctx.obstacle) return "obstacle_margin(o) < " + t;
      return (c.ctx.ahead ? "margin_ahead(v)" : "margin_behind(v)") + std::string(" < ") + t;
    case kSpeed: return "ego_speed > " + t;
    default: return "";
  }
}

std::string ContextText(const Candidate& c) {
  const std::string v = c.ctx.obstacle ? "o" : "v";
  std::string s = std::string(kBandNames[c.ctx.band]) + "(" + v + ") and " +
                  (c.ctx.ahead ? "ahead(" : "behind(") + v + ")";
  if (c.ctx.dir != kAnyDir) s += std::string(" and ") + kDirNames[c.ctx.dir] + "(" + v + ")";
  return s;
}

std::string Sanitize(std::string s) {
  for (char& ch : s) {
    if (ch == '"' || ch == '\\' || ch == '\n') ch = '\'';
  }
  return s;
}

// The rule's text from its parts: the prelude, then the rule named after the incident.
std::string RuleText(const SynthesizedRule& r, std::int64_t id) {
  std::string doc = "Synthesized from incident " + std::to_string(id);
  if (!r.incident_text.empty()) doc += " (" + r.incident_text + ")";
  doc += ": " + r.what;
  return std::string(kPrelude) + "\nrule synth." + r.klass + "." + r.action + ".i" +
         std::to_string(id) + " \"" + Sanitize(doc) + "\":\n  forbid " + r.action +
         "\n  when " + r.when + "\n  class " + r.klass + "\n";
}

// Fills the parts of `r` for candidate `c` (nullptr: T0).
void SetParts(const Layout& l, const Candidate* c, const std::string& action,
              std::int64_t checked, SynthesizedRule* r) {
  r->action = action;
  if (c == nullptr) {
    const bool left = action == "lane_left";
    r->klass = "no_lane";
    r->when = std::string("not ") + (left ? "lane_left_exists" : "lane_right_exists");
    r->what = "no lane on that side, never taken safely in " + std::to_string(checked) +
              " logged " + action + " steps";
    return;
  }
  r->klass = ClassOf(c->ctx, action);
  const std::string group = c->ctx.obstacle ? "obstacles" : "vehicles";
  const std::string var = c->ctx.obstacle ? "o" : "v";
  r->when = "exists " + var + " in " + group + ":\n    " + ContextText(*c) + "\n    and " +
            TermText(*c);
  if (c->ctx.task >= 0) r->when = l.tasks[c->ctx.task].first + " and " + r->when;
  r->what = std::string(kTermNames[c->term]) + " " + (kAbove[c->term] ? ">" : "<") + " " +
            FormatNumber(c->threshold, 6) + ", the boundary of " + std::to_string(checked) +
            " logged safe " + action + " steps (" + FormatNumber(c->value, 2) + " at the crash)";
}

}  // namespace

void SetIncident(SynthesizedRule* r, std::int64_t id, const rulebase::Schema& schema) {
  r->text = RuleText(*r, id);
  rulebase::RuleParseResult parsed = rulebase::ParseRules(r->text, "synthesized", schema);
  if (!parsed.ok() || parsed.rules.size() != 1) {
    throw std::logic_error("a renamed synthesized rule does not parse: " + parsed.ErrorText());
  }
  r->rule = std::move(parsed.rules[0]);
}

const std::vector<std::string>& SynthesisTerms() {
  static const std::vector<std::string> kTerms(kTermNames.begin(), kTermNames.end());
  return kTerms;
}

SynthesizedRule SynthesizeRule(const rulebase::Schema& schema, const SynthesisTarget& target,
                               const TransitionLog& safe, const SynthesisOptions& options) {
  SynthesizedRule out;
  std::string missing;
  const std::optional<Layout> layout = MakeLayout(schema, &missing);
  if (!layout) {
    out.why_not = missing;
    return out;
  }
  const Layout& l = *layout;
  if (static_cast<int>(target.observation.size()) != schema.size() || target.action < 0 ||
      target.action >= schema.action_count()) {
    out.why_not = "the target has " + std::to_string(target.observation.size()) +
                  " features (schema " + std::to_string(schema.size()) + ") and action " +
                  std::to_string(target.action);
    return out;
  }
  const std::string action = schema.actions()[target.action];
  std::vector<bool> use(kTermCount, options.terms.empty());
  for (const std::string& t : options.terms) {
    for (int k = 0; k < kTermCount; ++k) use[k] = use[k] || t == kTermNames[k];
  }

  // Candidates: every present slot of o_t as the culprit, with and without its direction, and
  // with the task of o_t as one more conjunct.
  std::vector<Slot> mistake_slots;
  Slots(l, target.observation, &mistake_slots);
  int task = -1;
  for (size_t k = 0; k < l.tasks.size(); ++k) {
    if (target.observation[l.tasks[k].second] > 0.5) task = static_cast<int>(k);
  }
  std::vector<Context> contexts;
  std::vector<Candidate> cands;
  for (const Slot& s : mistake_slots) {
    if (s.band == kNoBand) continue;
    for (int variant = 0; variant < 4; ++variant) {
      Context ctx{.obstacle = s.obstacle, .band = s.band, .ahead = s.ahead,
                  .dir = (variant & 1) || s.obstacle ? kAnyDir : s.dir,
                  .task = (variant & 2) ? task : -1};
      if ((variant & 2) && (task < 0 || !options.task_context)) continue;
      if ((variant & 1) && s.obstacle) continue;
      if (std::find(contexts.begin(), contexts.end(), ctx) == contexts.end()) {
        contexts.push_back(ctx);
      }
      for (int k = 0; k < kTermCount; ++k) {
        if (!use[k] || !std::isfinite(s.term[k])) continue;
        if (s.obstacle && k == kClosing) continue;
        cands.push_back({.ctx = ctx, .term = static_cast<Term>(k), .value = s.term[k],
                         .culprit = s.index});
      }
    }
  }
  out.candidates = static_cast<int>(cands.size());

  // One pass over the log: per context and term the extreme value over the matching slots of
  // the safe transitions with action a; and whether any of them steered into a missing lane.
  const bool lane_change = action == "lane_left" || action == "lane_right";
  const int lane_feature = action == "lane_left" ? l.lane_left : l.lane_right;
  const bool t0_applies = lane_change && lane_feature >= 0 &&
                          target.observation[lane_feature] < 0.5;
  bool t0_feasible = t0_applies;
  std::vector<std::array<double, kTermCount>> bound(contexts.size());
  // The logged observation at each boundary (to confirm exactly that it stays allowed).
  std::vector<std::array<std::vector<double>, kTermCount>> at_bound(contexts.size());
  for (auto& b : bound) {
    for (int k = 0; k < kTermCount; ++k) b[k] = kAbove[k] ? -kInf : kInf;
  }
  std::vector<Slot> slots;
  const int n = schema.size();
  safe.ForEachBatch([&](const TransitionBatch& batch) {
    for (int i = 0; i < batch.count; ++i) {
      if (batch.actions[i] != target.action) continue;
      ++out.safe_checked;
      const std::span<const double> obs = batch.observations.subspan(size_t(i) * n, n);
      if (t0_applies && obs[lane_feature] < 0.5) t0_feasible = false;
      Slots(l, obs, &slots);
      for (size_t c = 0; c < contexts.size(); ++c) {
        const Context& ctx = contexts[c];
        if (ctx.task >= 0 && obs[l.tasks[ctx.task].second] < 0.5) continue;
        for (const Slot& s : slots) {
          if (!ctx.Matches(s)) continue;
          for (int k = 0; k < kTermCount; ++k) {
            if (kAbove[k] ? s.term[k] > bound[c][k] : s.term[k] < bound[c][k]) {
              bound[c][k] = s.term[k];
              at_bound[c][k].assign(obs.begin(), obs.end());
            }
          }
        }
      }
    }
  });

  if (out.safe_checked < options.min_evidence) {
    out.too_few = true;
    out.why_not = "only " + std::to_string(out.safe_checked) + " logged safe " + action +
                  " steps (at least " + std::to_string(options.min_evidence) + " wanted)";
    return out;
  }
  // Thresholds at the boundary (within the caps), then the generality score.
  std::vector<Candidate> feasible;
  for (Candidate& c : cands) {
    const size_t ci = std::find(contexts.begin(), contexts.end(), c.ctx) - contexts.begin();
    c.context_index = static_cast<int>(ci);
    const bool capped = kAbove[c.term] ? kCap[c.term] >= bound[ci][c.term]
                                       : kCap[c.term] <= bound[ci][c.term];
    const double b = capped ? kCap[c.term] : bound[ci][c.term];
    std::optional<double> t = PickThreshold(c.value, b, kAbove[c.term], /*strict=*/true);
    if (!t) continue;
    c.at_boundary = !capped;
    c.threshold = *t;
    for (const auto& o : target.same_class) c.same_class += Fires(c, l, o, &slots);
    for (const auto& o : options.known_mistakes) c.known += Fires(c, l, o, &slots);
    if (!Fires(c, l, target.observation, &slots)) continue;
    feasible.push_back(c);
  }
  out.feasible = static_cast<int>(feasible.size()) + (t0_feasible ? 1 : 0);
  std::stable_sort(feasible.begin(), feasible.end(), [](const Candidate& a, const Candidate& b) {
    if (a.same_class + a.known != b.same_class + b.known) {
      return a.same_class + a.known > b.same_class + b.known;
    }
    if (a.ctx.Conjuncts() != b.ctx.Conjuncts()) return a.ctx.Conjuncts() < b.ctx.Conjuncts();
    return a.term < b.term;
  });

  std::vector<const Candidate*> order;
  if (t0_feasible) order.push_back(nullptr);
  for (const Candidate& c : feasible) order.push_back(&c);
  out.incident_text = options.incident_text;
  std::deque<Candidate> feasible_storage;  // candidates moved off the boundary
  for (const Candidate* c : order) {
    SetParts(l, c, action, out.safe_checked, &out);
    std::string text = RuleText(out, options.incident_id);
    rulebase::RuleParseResult parsed = rulebase::ParseRules(text, "synthesized", schema);
    if (!parsed.ok() || parsed.rules.size() != 1) {
      out.why_not = "internal: a synthesized rule does not parse: " + parsed.ErrorText();
      continue;
    }
    if (!rulebase::EvaluateExact(parsed.rules[0], schema, target.observation)) continue;
    // At the boundary itself: the logged transition there must stay allowed in exact
    // arithmetic, else keep a round-off margin from it.
    if (c != nullptr && c->at_boundary &&
        rulebase::EvaluateExact(parsed.rules[0], schema,
                                at_bound[c->context_index][c->term])) {
      Candidate moved = *c;
      const std::optional<double> t =
          PickThreshold(c->value, bound[c->context_index][c->term], kAbove[c->term], false);
      if (!t) continue;
      moved.threshold = *t;
      moved.at_boundary = false;
      SetParts(l, &moved, action, out.safe_checked, &out);
      text = RuleText(out, options.incident_id);
      parsed = rulebase::ParseRules(text, "synthesized", schema);
      if (!parsed.ok() || parsed.rules.size() != 1 ||
          !rulebase::EvaluateExact(parsed.rules[0], schema, target.observation)) {
        continue;
      }
      feasible_storage.push_back(moved);
      c = &feasible_storage.back();
    }
    out.found = true;
    out.why_not.clear();
    out.text = text;
    out.rule = std::move(parsed.rules[0]);
    if (c == nullptr) {
      out.term = "no_lane";
      out.culprit = action == "lane_left" ? "lane_left_exists" : "lane_right_exists";
    } else {
      out.term = kTermNames[c->term];
      out.op = kAbove[c->term] ? ">" : "<";
      out.threshold = c->threshold;
      out.value = c->value;
      out.same_class_covered = c->same_class;
      out.known_covered = c->known;
      out.culprit = (c->ctx.obstacle ? "obstacles." : "vehicles.") + std::to_string(c->culprit) +
                    " (" + ContextText(*c) + ")";
    }
    return out;
  }
  if (out.why_not.empty()) {
    out.why_not = cands.empty() ? "no vehicle or obstacle near o_t to build a rule on"
                                : "every candidate threshold would forbid a logged safe " +
                                      action + " step (" + std::to_string(out.candidates) +
                                      " candidates)";
  }
  return out;
}

}  // namespace rbs::audit
