#include "audit/rule_synthesis.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>

#include "rulebase/deadlock.h"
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
  // T3: a second threshold on the same slot (both must hold).
  bool pair = false;
  Term term2 = kGap;
  double value2 = 0, threshold2 = 0;
};

// True when term `k` with value `x` lies beyond threshold `t` on its danger side.
bool Beyond(Term k, double x, double t) { return kAbove[k] ? x > t : x < t; }

// The danger coordinate of a term value: larger is more dangerous (its own inverse).
double Danger(Term k, double x) { return kAbove[k] ? x : -x; }

// A slot meets the candidate's term condition(s) (the ttc's product form for the first).
bool SlotFires(const Candidate& c, const Slot& s) {
  const bool first = c.term == kTtc ? s.closing > 0 && s.gap < c.threshold * s.closing
                                    : Beyond(c.term, s.term[c.term], c.threshold);
  if (!first || !c.pair) return first;
  return c.term2 == kTtc ? s.closing > 0 && s.gap < c.threshold2 * s.closing
                         : Beyond(c.term2, s.term[c.term2], c.threshold2);
}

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
    if (c.ctx.Matches(s) && SlotFires(c, s)) return true;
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
         "\n  when " + r.when + "\n  class " + r.klass + "\n" +
         (r.severity != rulebase::kDefaultSeverity
              ? "  severity " + std::to_string(r.severity) + "\n"
              : std::string());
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
  const auto bound = [](Term k, double t) {
    return std::string(kTermNames[k]) + " " + (kAbove[k] ? ">" : "<") + " " + FormatNumber(t, 6);
  };
  if (!c->pair) {
    r->what = bound(c->term, c->threshold) + ", the boundary of " + std::to_string(checked) +
              " logged safe " + action + " steps (" + FormatNumber(c->value, 2) + " at the crash)";
    return;
  }
  Candidate second = *c;
  second.term = c->term2;
  second.threshold = c->threshold2;
  r->when += "\n    and " + TermText(second);
  r->what = bound(c->term, c->threshold) + " and " + bound(c->term2, c->threshold2) +
            ", together the boundary of " + std::to_string(checked) + " logged safe " + action +
            " steps (" + FormatNumber(c->value, 2) + " and " + FormatNumber(c->value2, 2) +
            " at the crash)";
}

// The first term's condition on a slot, as the rule text writes it (ttc in product form).
bool TermFires(Term k, const Slot& s, double t) {
  return k == kTtc ? s.closing > 0 && s.gap < t * s.closing : Beyond(k, s.term[k], t);
}

// A threshold for term `k` between the mistake's `value` and the data's `boundary`, within the
// term's cap; a round-off margin is kept from a data boundary, none from the cap.
std::optional<double> PickWithin(Term k, double value, double boundary) {
  const bool capped = kAbove[k] ? kCap[k] >= boundary : kCap[k] <= boundary;
  return PickThreshold(value, capped ? kCap[k] : boundary, kAbove[k], capped);
}

// A T3 candidate under search.
struct PairSearch {
  Candidate c;
  double a = -kInf;                         // pass 1: the first term's boundary (danger coords)
  std::array<double, 2> t1{};               // the two first thresholds tried
  std::array<bool, 2> ok{};
  std::array<double, 2> b{-kInf, -kInf};    // pass 2: the second term's boundary per t1
};

// Every ordered pair of distinct terms of one culprit slot in one context.
std::vector<PairSearch> PairSeeds(const std::vector<Candidate>& singles) {
  std::vector<PairSearch> pairs;
  for (const Candidate& x : singles) {
    for (const Candidate& y : singles) {
      if (x.term == y.term || x.culprit != y.culprit || !(x.ctx == y.ctx)) continue;
      PairSearch p;
      p.c = x;
      p.c.pair = true;
      p.c.term2 = y.term;
      p.c.value2 = y.value;
      pairs.push_back(p);
    }
  }
  return pairs;
}

// After pass 1: the general first threshold and the one halfway to the mistake.
void PlaceFirst(PairSearch* p) {
  const Term k = p->c.term;
  const std::optional<double> general = PickWithin(k, p->c.value, Danger(k, p->a));
  if (!general) return;
  p->t1[0] = *general;
  p->ok[0] = true;
  const std::optional<double> mid = PickWithin(k, p->c.value, (*general + p->c.value) / 2);
  p->ok[1] = mid && *mid != *general;
  if (p->ok[1]) p->t1[1] = *mid;
}

// After pass 2: the candidate with the most general first threshold that admits a second.
std::optional<Candidate> PlaceSecond(const PairSearch& p) {
  const Term k2 = p.c.term2;
  for (int i = 0; i < 2; ++i) {
    if (!p.ok[i]) continue;
    const std::optional<double> t2 = PickWithin(k2, p.c.value2, Danger(k2, p.b[i]));
    if (!t2) continue;
    Candidate c = p.c;
    c.threshold = p.t1[i];
    c.threshold2 = *t2;
    return c;
  }
  return std::nullopt;
}

// T3 (issue 22): two thresholds on the culprit slot, for the mistakes no single threshold
// separates from the logged safe transitions. For the ordered term pair (k1, k2) of a context,
// the first threshold goes to the boundary of the safe slots whose k2 is at least as dangerous
// as the mistake's (those pass the second test whatever its threshold), or, when the second
// cannot then be placed, halfway from there to the mistake; the second threshold goes to the
// boundary of the safe slots beyond the first. Two passes over the log; a round-off margin is
// kept from a data boundary (the verifier's exact false-positive check has the last word).
std::vector<Candidate> PairCandidates(const Layout& l, const std::vector<Context>& contexts,
                                      const std::vector<Candidate>& singles, int action,
                                      const TransitionLog& safe, int n) {
  std::vector<PairSearch> pairs = PairSeeds(singles);
  if (pairs.empty()) return {};
  std::vector<std::vector<int>> by_context(contexts.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    const size_t ci =
        std::find(contexts.begin(), contexts.end(), pairs[i].c.ctx) - contexts.begin();
    by_context[ci].push_back(static_cast<int>(i));
  }
  std::vector<Slot> slots;
  const auto pass = [&](const std::function<void(PairSearch&, const Slot&)>& visit) {
    safe.ForEachBatch([&](const TransitionBatch& batch) {
      for (int i = 0; i < batch.count; ++i) {
        if (batch.actions[i] != action) continue;
        const std::span<const double> obs = batch.observations.subspan(size_t(i) * n, n);
        Slots(l, obs, &slots);
        for (size_t c = 0; c < contexts.size(); ++c) {
          if (by_context[c].empty()) continue;
          const Context& ctx = contexts[c];
          if (ctx.task >= 0 && obs[l.tasks[ctx.task].second] < 0.5) continue;
          for (const Slot& s : slots) {
            if (!ctx.Matches(s)) continue;
            for (int k : by_context[c]) visit(pairs[k], s);
          }
        }
      }
    });
  };
  pass([](PairSearch& p, const Slot& s) {
    if (Danger(p.c.term2, s.term[p.c.term2]) >= Danger(p.c.term2, p.c.value2)) {
      p.a = std::max(p.a, Danger(p.c.term, s.term[p.c.term]));
    }
  });
  for (PairSearch& p : pairs) PlaceFirst(&p);
  pass([](PairSearch& p, const Slot& s) {
    for (int i = 0; i < 2; ++i) {
      if (p.ok[i] && TermFires(p.c.term, s, p.t1[i])) {
        p.b[i] = std::max(p.b[i], Danger(p.c.term2, s.term[p.c.term2]));
      }
    }
  });
  std::vector<Candidate> out;
  for (const PairSearch& p : pairs) {
    if (std::optional<Candidate> c = PlaceSecond(p)) out.push_back(*c);
  }
  return out;
}

// T4 (issue 22): where on the task's road the ego was, for a deadlock entry with no vehicle or
// obstacle to blame (the ego merge's ramp before its end). `feature` indices into the
// observation; danger on the `above` side of each threshold.
struct Position {
  std::array<int, 2> feature{-1, -1};
  std::array<bool, 2> above{};
  std::array<double, 2> value{}, threshold{};
  bool pair = false;
  int same_class = 0, known = 0;
  bool Fires(std::span<const double> obs) const {
    for (int i = 0; i < (pair ? 2 : 1); ++i) {
      const double x = obs[feature[i]];
      if (above[i] ? !(x > threshold[i]) : !(x < threshold[i])) return false;
    }
    return true;
  }
};

// The feasible T4 boxes over the ego's x and y: singles, else pairs searched as T3 does, over
// the logged safe transitions of the task with the action (none without such evidence).
std::vector<Position> PositionCandidates(const rulebase::Schema& schema,
                                         const std::vector<std::array<double, 2>>& points,
                                         std::span<const double> mistake) {
  std::vector<Position> out;
  if (points.empty()) return out;
  const std::array<int, 2> features = {schema.FlatIndex("ego.x"), schema.FlatIndex("ego.y")};
  const auto danger = [](bool above, double x) { return above ? x : -x; };
  for (int f = 0; f < 2; ++f) {
    for (bool above : {true, false}) {
      double boundary = -kInf;
      for (const auto& p : points) boundary = std::max(boundary, danger(above, p[f]));
      const std::optional<double> t =
          PickThreshold(mistake[features[f]], danger(above, boundary), above, false);
      if (!t) continue;
      Position c;
      c.feature = {features[f], -1};
      c.above = {above, false};
      c.value = {mistake[features[f]], 0};
      c.threshold = {*t, 0};
      out.push_back(c);
    }
  }
  if (!out.empty()) return out;
  for (int f1 = 0; f1 < 2; ++f1) {
    const int f2 = 1 - f1;
    for (bool above1 : {true, false}) {
      for (bool above2 : {true, false}) {
        const double m1 = mistake[features[f1]], m2 = mistake[features[f2]];
        double a = -kInf;
        for (const auto& p : points) {
          if (danger(above2, p[f2]) >= danger(above2, m2)) a = std::max(a, danger(above1, p[f1]));
        }
        std::optional<double> t1 = PickThreshold(m1, danger(above1, a), above1, false);
        if (!t1) continue;
        for (int variant = 0; variant < 2; ++variant) {
          if (variant == 1) {
            t1 = PickThreshold(m1, (*t1 + m1) / 2, above1, false);
            if (!t1) break;
          }
          double b = -kInf;
          for (const auto& p : points) {
            if (above1 ? p[f1] > *t1 : p[f1] < *t1) b = std::max(b, danger(above2, p[f2]));
          }
          const std::optional<double> t2 = PickThreshold(m2, danger(above2, b), above2, false);
          if (!t2) continue;
          Position c;
          c.pair = true;
          c.feature = {features[f1], features[f2]};
          c.above = {above1, above2};
          c.value = {m1, m2};
          c.threshold = {*t1, *t2};
          out.push_back(c);
          break;
        }
      }
    }
  }
  return out;
}

// The rule parts of a T4 box.
void SetPositionParts(const rulebase::Schema& schema, const Position& c,
                      const std::string& task_feature, const std::string& action,
                      std::int64_t checked, SynthesizedRule* r) {
  r->action = action;
  r->klass = "deadlock_entry";
  std::string box;
  for (int i = 0; i < (c.pair ? 2 : 1); ++i) {
    box += std::string(i ? " and " : "") + schema.flat()[c.feature[i]].name +
           (c.above[i] ? " > " : " < ") + FormatNumber(c.threshold[i], 6);
  }
  r->when = task_feature + " and " + box;
  r->what = box + ": where on the road the ego drove into the all-forbidden state; no logged "
                  "safe " + action + " step there (" + std::to_string(checked) + " checked)";
}

// T4 as a finished rule, or nullopt: the positions of the logged safe transitions of o_t's
// task with the action, the most general feasible box, its text checked exactly on o_t.
std::optional<SynthesizedRule> SynthesizePosition(const rulebase::Schema& schema,
                                                  const Layout& l, const SynthesisTarget& target,
                                                  const TransitionLog& safe,
                                                  const SynthesisOptions& options, int task,
                                                  SynthesizedRule out) {
  const int n = schema.size();
  const int task_offset = l.tasks[task].second;
  const int fx = schema.FlatIndex("ego.x"), fy = schema.FlatIndex("ego.y");
  if (fx < 0 || fy < 0) return std::nullopt;
  std::vector<std::array<double, 2>> points;
  safe.ForEachBatch([&](const TransitionBatch& batch) {
    for (int i = 0; i < batch.count; ++i) {
      if (batch.actions[i] != target.action) continue;
      const std::span<const double> obs = batch.observations.subspan(size_t(i) * n, n);
      if (obs[task_offset] > 0.5) points.push_back({obs[fx], obs[fy]});
    }
  });
  std::vector<Position> boxes = PositionCandidates(schema, points, target.observation);
  out.candidates += 8;
  out.feasible += static_cast<int>(boxes.size());
  for (Position& b : boxes) {
    for (const auto& o : target.same_class) b.same_class += b.Fires(o);
    for (const auto& o : options.known_mistakes) b.known += b.Fires(o);
  }
  std::stable_sort(boxes.begin(), boxes.end(), [](const Position& a, const Position& b) {
    return a.same_class + a.known > b.same_class + b.known;
  });
  const std::string action = schema.actions()[target.action];
  for (const Position& b : boxes) {
    SetPositionParts(schema, b, l.tasks[task].first, action,
                     static_cast<std::int64_t>(points.size()), &out);
    const std::string text = RuleText(out, options.incident_id);
    rulebase::RuleParseResult parsed = rulebase::ParseRules(text, "synthesized", schema);
    if (!parsed.ok() || parsed.rules.size() != 1) continue;
    if (!rulebase::EvaluateExact(parsed.rules[0], schema, target.observation)) continue;
    out.found = true;
    out.why_not.clear();
    out.text = text;
    out.rule = std::move(parsed.rules[0]);
    out.term = schema.flat()[b.feature[0]].name;
    out.op = b.above[0] ? ">" : "<";
    out.threshold = b.threshold[0];
    out.value = b.value[0];
    if (b.pair) {
      out.term2 = schema.flat()[b.feature[1]].name;
      out.op2 = b.above[1] ? ">" : "<";
      out.threshold2 = b.threshold[1];
      out.value2 = b.value[1];
    }
    out.same_class_covered = b.same_class;
    out.known_covered = b.known;
    out.culprit = "ego (" + l.tasks[task].first + ")";
    return out;
  }
  return std::nullopt;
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

int LibrarySeverity(const std::vector<rulebase::Rule>& library, const rulebase::Schema& schema,
                    const std::string& klass, const std::string& action) {
  const auto& names = schema.actions();
  const auto at = std::find(names.begin(), names.end(), action);
  const int a = at == names.end() ? -1 : static_cast<int>(at - names.begin());
  auto forbids = [a](const rulebase::Rule& r) {
    return std::find(r.actions.begin(), r.actions.end(), a) != r.actions.end();
  };
  int both = -1, same_class = -1, same_action = -1;
  for (const rulebase::Rule& r : library) {
    if (r.mistake_class == klass && forbids(r)) both = std::max(both, r.severity);
    if (r.mistake_class == klass) same_class = std::max(same_class, r.severity);
    if (forbids(r) && r.severity < rulebase::kUnresolvedSeverity) {
      same_action = std::max(same_action, r.severity);
    }
  }
  if (both >= 0) return both;
  if (same_class >= 0) return same_class;
  if (same_action >= 0) return same_action;
  return rulebase::kDefaultSeverity;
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
  if (feasible.empty() && !t0_feasible && options.two_thresholds) {
    const std::vector<Candidate> pairs =
        PairCandidates(l, contexts, cands, target.action, safe, n);
    out.candidates += static_cast<int>(pairs.size());
    for (Candidate c : pairs) {
      c.context_index =
          static_cast<int>(std::find(contexts.begin(), contexts.end(), c.ctx) - contexts.begin());
      for (const auto& o : target.same_class) c.same_class += Fires(c, l, o, &slots);
      for (const auto& o : options.known_mistakes) c.known += Fires(c, l, o, &slots);
      if (Fires(c, l, target.observation, &slots)) feasible.push_back(c);
    }
  }
  out.feasible = static_cast<int>(feasible.size()) + (t0_feasible ? 1 : 0);
  std::stable_sort(feasible.begin(), feasible.end(), [](const Candidate& a, const Candidate& b) {
    if (a.same_class + a.known != b.same_class + b.known) {
      return a.same_class + a.known > b.same_class + b.known;
    }
    if (a.ctx.Conjuncts() != b.ctx.Conjuncts()) return a.ctx.Conjuncts() < b.ctx.Conjuncts();
    if (a.term != b.term) return a.term < b.term;
    return a.pair && b.pair && a.term2 < b.term2;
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
      if (c->pair) {
        out.term2 = kTermNames[c->term2];
        out.op2 = kAbove[c->term2] ? ">" : "<";
        out.threshold2 = c->threshold2;
        out.value2 = c->value2;
      }
      out.same_class_covered = c->same_class;
      out.known_covered = c->known;
      out.culprit = (c->ctx.obstacle ? "obstacles." : "vehicles.") + std::to_string(c->culprit) +
                    " (" + ContextText(*c) + ")";
    }
    return out;
  }
  if (options.position_context && task >= 0 && !t0_feasible && feasible.empty()) {
    if (std::optional<SynthesizedRule> r =
            SynthesizePosition(schema, l, target, safe, options, task, out)) {
      return *r;
    }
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
