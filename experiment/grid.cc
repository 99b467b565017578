#include "experiment/grid.h"

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>

#include "json/json.h"

namespace rbs::experiment {
namespace {

using json::Json;

// Flags the grid sets itself.
const std::vector<std::string>& ReservedFlags() {
  static const std::vector<std::string> kFlags = {"--algo",  "--env", "--steps",
                                                  "--seed",  "--out", "--agents"};
  return kFlags;
}

bool ValidName(const std::string& s) {
  if (s.empty() || s == "." || s == "..") return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '_' || c == '-' || c == '.';
  });
}

class Reader {
 public:
  explicit Reader(std::string where) : where_(std::move(where)) {}

  [[noreturn]] void Fail(const std::string& what) const { throw InputError(where_ + ": " + what); }

  void OnlyKeys(const Json& obj, const std::vector<std::string>& allowed,
                const std::string& context) const {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      if (std::find(allowed.begin(), allowed.end(), it.key()) != allowed.end()) continue;
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      Fail("unknown key " + json::Quote(it.key()) + context + " (allowed: " + list + ")");
    }
  }

  std::string String(const Json& v, const std::string& key) const {
    if (!v.is_string()) Fail("\"" + key + "\" must be a string, got " + Got(v));
    return v.get<std::string>();
  }

  std::int64_t Positive(const Json& v, const std::string& key) const {
    if (!v.is_number_integer() || v.get<std::int64_t>() <= 0) {
      Fail("\"" + key + "\" must be a positive integer, got " + Got(v));
    }
    return v.get<std::int64_t>();
  }

  std::vector<std::string> Strings(const Json& v, const std::string& key, bool non_empty) const {
    if (!v.is_array() || (non_empty && v.empty())) {
      Fail("\"" + key + "\" must be a" + std::string(non_empty ? " non-empty" : "n") +
           " array of strings, got " + Got(v));
    }
    std::vector<std::string> out;
    for (const Json& e : v) {
      if (!e.is_string()) Fail("\"" + key + "\" must hold strings only, got " + Got(e));
      out.push_back(e.get<std::string>());
    }
    return out;
  }

  std::vector<std::uint64_t> Seeds(const Json& v) const {
    if (!v.is_array() || v.empty()) {
      Fail("\"seeds\" must be a non-empty array of integers >= 0, got " + Got(v));
    }
    std::vector<std::uint64_t> out;
    for (const Json& e : v) {
      if (!e.is_number_integer() || (e.is_number_integer() && !e.is_number_unsigned() &&
                                     e.get<std::int64_t>() < 0)) {
        Fail("\"seeds\" must hold integers >= 0, got " + Got(e));
      }
      const std::uint64_t s = e.get<std::uint64_t>();
      if (std::find(out.begin(), out.end(), s) != out.end()) {
        Fail("\"seeds\" repeats " + std::to_string(s));
      }
      out.push_back(s);
    }
    return out;
  }

  void Algorithms(const std::vector<std::string>& algos, const std::vector<std::string>& known,
                  const std::string& key) const {
    std::set<std::string> seen;
    for (const std::string& a : algos) {
      if (!known.empty() && std::find(known.begin(), known.end(), a) == known.end()) {
        std::string list;
        for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
        Fail("\"" + key + "\": unknown algorithm " + json::Quote(a) + " (one of " + list + ")");
      }
      if (!seen.insert(a).second) Fail("\"" + key + "\" repeats " + json::Quote(a));
    }
  }

  void Args(const std::vector<std::string>& args, const std::string& key) const {
    for (const std::string& a : args) {
      for (const std::string& r : ReservedFlags()) {
        if (a == r || a.rfind(r + "=", 0) == 0) {
          Fail("\"" + key + "\" may not set " + r + " (the grid sets it)");
        }
      }
    }
  }

 private:
  static std::string Got(const Json& v) {
    std::string text = json::Dump(v);
    if (text.size() > 40) text = text.substr(0, 37) + "...";
    return std::string(json::TypeName(v)) + " " + text;
  }
  std::string where_;
};

Setting ParseSetting(const Json& s, const Reader& r, size_t index) {
  const std::string at = "settings[" + std::to_string(index) + "]";
  if (!s.is_object()) r.Fail("\"" + at + "\" must be an object");
  r.OnlyKeys(s, {"name", "algorithms", "args", "agents", "steps"}, " in " + at);
  Setting out;
  const Json* name = json::Find(s, "name");
  if (name == nullptr) r.Fail("\"" + at + "\" needs a \"name\"");
  out.name = r.String(*name, at + ".name");
  if (!ValidName(out.name)) {
    r.Fail("\"" + at + ".name\" must be letters, digits, '_', '-' or '.', got \"" + out.name +
           "\"");
  }
  if (const Json* v = json::Find(s, "algorithms")) {
    out.algorithms = r.Strings(*v, at + ".algorithms", true);
  }
  if (const Json* v = json::Find(s, "args")) out.args = r.Strings(*v, at + ".args", false);
  if (const Json* v = json::Find(s, "agents")) {
    const std::int64_t k = r.Positive(*v, at + ".agents");
    if (k > 256) r.Fail("\"" + at + ".agents\" must be at most 256, got " + std::to_string(k));
    out.agents = static_cast<int>(k);
  }
  if (const Json* v = json::Find(s, "steps")) out.steps = r.Positive(*v, at + ".steps");
  return out;
}

}  // namespace

GridConfig ParseGridConfig(const std::string& text, const std::string& where,
                           const std::vector<std::string>& known_algorithms) {
  std::string error;
  const std::optional<Json> doc = json::Parse(text, &error, {.unique_keys = true});
  if (!doc) throw InputError(where + ": " + error);
  const Reader r(where);
  if (!doc->is_object()) r.Fail("the config must be a JSON object");
  r.OnlyKeys(*doc, {"name", "description", "env", "steps", "seeds", "algorithms", "args",
                    "settings"}, "");
  GridConfig c;
  if (const Json* v = json::Find(*doc, "name")) c.name = r.String(*v, "name");
  if (const Json* v = json::Find(*doc, "description")) r.String(*v, "description");
  if (const Json* v = json::Find(*doc, "env")) c.env = r.String(*v, "env");
  const Json* steps = json::Find(*doc, "steps");
  if (steps == nullptr) r.Fail("\"steps\" is missing (steps per run, e.g. 1000000)");
  c.steps = r.Positive(*steps, "steps");
  const Json* seeds = json::Find(*doc, "seeds");
  if (seeds == nullptr) r.Fail("\"seeds\" is missing (e.g. [1, 2, 3])");
  c.seeds = r.Seeds(*seeds);
  if (const Json* v = json::Find(*doc, "algorithms")) {
    c.algorithms = r.Strings(*v, "algorithms", true);
    r.Algorithms(c.algorithms, known_algorithms, "algorithms");
  }
  if (const Json* v = json::Find(*doc, "args")) c.args = r.Strings(*v, "args", false);
  r.Args(c.args, "args");
  if (const Json* v = json::Find(*doc, "settings")) {
    if (!v->is_array() || v->empty()) r.Fail("\"settings\" must be a non-empty array of objects");
    std::set<std::string> names;
    for (size_t i = 0; i < v->size(); ++i) {
      Setting s = ParseSetting((*v)[i], r, i);
      if (!names.insert(s.name).second) r.Fail("two settings are named \"" + s.name + "\"");
      const std::string at = "settings[" + std::to_string(i) + "]";
      r.Algorithms(s.algorithms, known_algorithms, at + ".algorithms");
      r.Args(s.args, at + ".args");
      if (s.algorithms.empty() && c.algorithms.empty()) {
        r.Fail("\"" + at + "\" has no \"algorithms\" and the grid has none either");
      }
      c.settings.push_back(std::move(s));
    }
  } else {
    if (c.algorithms.empty()) r.Fail("\"algorithms\" is missing (e.g. [\"ppo\", \"ppo-rs\"])");
    c.settings.push_back(Setting{});
  }
  return c;
}

GridConfig LoadGridConfig(const std::string& path,
                          const std::vector<std::string>& known_algorithms) {
  std::ifstream f(path);
  if (!f) throw InputError("cannot read the config \"" + path + "\"");
  std::stringstream text;
  text << f.rdbuf();
  return ParseGridConfig(text.str(), path, known_algorithms);
}

std::vector<RunSpec> ExpandGrid(const GridConfig& c) {
  std::vector<RunSpec> runs;
  for (const Setting& s : c.settings) {
    const std::vector<std::string>& algos = s.algorithms.empty() ? c.algorithms : s.algorithms;
    for (const std::string& algo : algos) {
      for (std::uint64_t seed : c.seeds) {
        RunSpec r;
        r.setting = s.name;
        r.algo = algo;
        r.env = c.env;
        r.seed = seed;
        r.steps = s.steps > 0 ? s.steps : c.steps;
        r.agents = s.agents;
        r.id = s.name + "/" + algo + "/seed-" + std::to_string(seed);
        r.train_args = {"--algo", algo, "--env", c.env, "--steps", std::to_string(r.steps),
                        "--seed", std::to_string(seed)};
        if (s.agents > 1) {
          r.train_args.push_back("--agents");
          r.train_args.push_back(std::to_string(s.agents));
        }
        r.train_args.insert(r.train_args.end(), c.args.begin(), c.args.end());
        r.train_args.insert(r.train_args.end(), s.args.begin(), s.args.end());
        runs.push_back(std::move(r));
      }
    }
  }
  return runs;
}

std::string GridJson(const GridConfig& c, const std::vector<RunSpec>& runs) {
  std::string out = "{\"name\": " + json::Quote(c.name) + ", \"env\": " + json::Quote(c.env) +
                    ", \"runs\": [\n";
  for (size_t i = 0; i < runs.size(); ++i) {
    const RunSpec& r = runs[i];
    Json args = Json::array();
    for (const auto& a : r.train_args) args.push_back(a);
    out += "  {\"id\": " + json::Quote(r.id) + ", \"setting\": " + json::Quote(r.setting) +
           ", \"algo\": " + json::Quote(r.algo) + ", \"seed\": " + std::to_string(r.seed) +
           ", \"steps\": " + std::to_string(r.steps) + ", \"agents\": " +
           std::to_string(r.agents) + ", \"args\": " + json::Dump(args) + "}" +
           (i + 1 < runs.size() ? ",\n" : "\n");
  }
  return out + "]}\n";
}

std::string ShellQuote(const std::string& s) {
  const bool plain = !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           std::string("_-./=:,+@%").find(c) != std::string::npos;
  });
  if (plain) return s;
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string ShellCommand(const std::vector<std::string>& argv) {
  std::string out;
  for (const auto& a : argv) out += (out.empty() ? "" : " ") + ShellQuote(a);
  return out;
}

}  // namespace rbs::experiment
