#include "rulebase/obs_csv.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <string_view>

#include "rulebase/rules.h"

namespace rbs::rulebase {
namespace {

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (const char c : line) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur.push_back(c);
    }
  }
  out.push_back(cur);
  for (std::string& s : out) {  // trim spaces
    const auto b = s.find_first_not_of(" \t");
    const auto e = s.find_last_not_of(" \t");
    s = b == std::string::npos ? "" : s.substr(b, e - b + 1);
  }
  return out;
}

std::string Closest(const std::string& name, const Schema& schema) {
  std::string best;
  int best_d = 4;
  for (const FlatFeature& f : schema.flat()) {
    const int d = EditDistance(name, f.name);
    if (d < best_d) {
      best_d = d;
      best = f.name;
    }
  }
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

std::string Range(const FlatFeature& f) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "[%g, %g]", f.lo, f.hi);
  return buf;
}

enum ColumnKind { kFeatureCol, kActionCol, kTaskCol, kEpisodeCol, kStepCol };
struct Column {
  ColumnKind kind = kFeatureCol;
  int index = -1;
};

struct Row {
  double* values;  // schema.size() zeros to fill
  int action = -1;
  std::string task = "imported";
  std::int64_t episode = 0, step = 0;
};

// A cell as it is quoted in a message: at most 40 characters, so that a huge cell keeps the
// error on one short line.
std::string Clip(const std::string& v) {
  constexpr std::size_t kMax = 40;
  return v.size() <= kMax ? v : v.substr(0, kMax - 3) + "...";
}

// Decimal numbers only: an optional sign, digits with an optional point, an optional exponent
// ("5", "-0.5", ".5", "5.", "1e-3"). strtod alone would also read hex ("0x10", "0x1p4"),
// "inf", "nan" and "infinity".
bool IsDecimal(const std::string& v) {
  std::size_t i = 0;
  const std::size_t n = v.size();
  if (i < n && (v[i] == '+' || v[i] == '-')) ++i;
  std::size_t digits = 0;
  while (i < n && v[i] >= '0' && v[i] <= '9') ++i, ++digits;
  if (i < n && v[i] == '.') {
    ++i;
    while (i < n && v[i] >= '0' && v[i] <= '9') ++i, ++digits;
  }
  if (digits == 0) return false;
  if (i < n && (v[i] == 'e' || v[i] == 'E')) {
    ++i;
    if (i < n && (v[i] == '+' || v[i] == '-')) ++i;
    std::size_t exp_digits = 0;
    while (i < n && v[i] >= '0' && v[i] <= '9') ++i, ++exp_digits;
    if (exp_digits == 0) return false;
  }
  return i == n;
}

bool Bad(std::string* message, const std::string& text) {
  *message = text;
  return false;
}

// One data row; false with *message naming the column, the value and what is allowed.
bool ParseRow(const std::vector<std::string>& cells, const std::vector<Column>& cols,
              const Schema& schema, Row* row, std::string* message) {
  for (std::size_t k = 0; k < cols.size(); ++k) {
    const std::string& v = cells[k];
    const Column& c = cols[k];
    if (c.kind == kActionCol) {
      row->action = schema.ActionIndex(v);
      if (row->action < 0) {
        std::string names;
        for (const std::string& n : schema.actions()) names += (names.empty() ? "" : ", ") + n;
        return Bad(message, "column 'action': '" + Clip(v) + "' is not an action (" + names + ")");
      }
      continue;
    }
    if (c.kind == kTaskCol) {
      if (v.empty()) return Bad(message, "column 'task' is empty");
      row->task = v;
      continue;
    }
    char* end = nullptr;
    errno = 0;
    if (c.kind == kEpisodeCol || c.kind == kStepCol) {
      const long long n = std::strtoll(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || errno != 0 || n < 0) {
        return Bad(message, std::string("column '") + (c.kind == kStepCol ? "step" : "episode") +
                              "': '" + Clip(v) + "' is not a non-negative integer");
      }
      (c.kind == kStepCol ? row->step : row->episode) = n;
      continue;
    }
    const FlatFeature& f = schema.flat()[static_cast<std::size_t>(c.index)];
    if (!IsDecimal(v)) {
      return Bad(message, "column '" + f.name + "': '" + Clip(v) + "' is not a number");
    }
    const double d = std::strtod(v.c_str(), &end);
    if (*end != '\0' || !std::isfinite(d)) {
      return Bad(message, "column '" + f.name + "': '" + Clip(v) + "' is out of range");
    }
    if (f.type == FeatureType::kBool && d != 0.0 && d != 1.0) {
      return Bad(message, "column '" + f.name + "': " + Clip(v) + " is not 0 or 1 (a bool feature)");
    }
    if (d < f.lo || d > f.hi) {
      return Bad(message, "column '" + f.name + "': " + Clip(v) + " is outside the feature's range " +
                            Range(f));
    }
    row->values[c.index] = d;
  }
  return true;
}

}  // namespace

std::optional<ObservationTable> ParseObservationCsv(const std::string& text,
                                                    const std::string& file_name,
                                                    const Schema& schema, bool require_action,
                                                    std::string* error) {
  auto fail = [&](int line, const std::string& message) {
    if (error != nullptr) {
      *error = file_name + ":" + std::to_string(line) + ": " + message;
      // One line of at most 400 characters, as the rule parser's errors.
      if (error->size() > 400) *error = error->substr(0, 397) + "...";
    }
    return std::nullopt;
  };
  // A UTF-8 byte-order mark (spreadsheets write one) is not part of the first column's name.
  const std::size_t start = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
  if (const std::size_t nul = text.find('\0', start); nul != std::string::npos) {
    const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + nul, '\n'));
    return fail(line, "unexpected byte 0x00 (NUL); a CSV file is text");
  }
  std::vector<std::string> lines;
  {
    std::string cur;
    for (const char c : std::string_view(text).substr(start)) {
      if (c == '\n') {
        lines.push_back(cur);
        cur.clear();
      } else {
        cur.push_back(c);
      }
    }
    if (!cur.empty()) lines.push_back(cur);
  }
  if (lines.empty()) return fail(1, "empty file: expected a header row naming the columns");
  std::vector<Column> cols;
  std::vector<bool> seen(static_cast<std::size_t>(schema.size()), false);
  ObservationTable t;
  bool have[5] = {false, false, false, false, false};
  for (const std::string& name : SplitCsvLine(lines[0])) {
    Column c;
    if (name == "action") c.kind = kActionCol;
    else if (name == "task") c.kind = kTaskCol;
    else if (name == "episode") c.kind = kEpisodeCol;
    else if (name == "step") c.kind = kStepCol;
    else {
      c.index = schema.FlatIndex(name);
      if (c.index < 0) {
        return fail(1, "unknown column '" + Clip(name) + "'" + Closest(name, schema) +
                           ": columns are the schema's feature names, action, task, episode, "
                           "step");
      }
      if (seen[static_cast<std::size_t>(c.index)]) {
        return fail(1, "column '" + Clip(name) + "' appears twice");
      }
      seen[static_cast<std::size_t>(c.index)] = true;
    }
    if (c.kind != kFeatureCol) {
      if (have[c.kind]) return fail(1, "column '" + name + "' appears twice");
      have[c.kind] = true;
    }
    cols.push_back(c);
  }
  t.has_action = have[kActionCol];
  if (require_action && !t.has_action) {
    return fail(1, "no 'action' column: every row needs the action taken, by name (" +
                       [&] {
                         std::string a;
                         for (const std::string& n : schema.actions()) a += (a.empty() ? "" : " ") + n;
                         return a;
                       }() + ")");
  }
  const std::size_t dim = static_cast<std::size_t>(schema.size());
  for (std::size_t ln = 1; ln < lines.size(); ++ln) {
    const int line = static_cast<int>(ln) + 1;
    if (lines[ln].find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::vector<std::string> cells = SplitCsvLine(lines[ln]);
    if (cells.size() != cols.size()) {
      return fail(line, "expected " + std::to_string(cols.size()) + " fields (as in the header), "
                        "got " + std::to_string(cells.size()));
    }
    t.observations.resize(t.observations.size() + dim, 0.0);
    Row row{t.observations.data() + t.observations.size() - dim};
    std::string message;
    if (!ParseRow(cells, cols, schema, &row, &message)) return fail(line, message);
    t.actions.push_back(row.action);
    t.tasks.push_back(row.task);
    t.episodes.push_back(row.episode);
    t.steps.push_back(row.step);
    ++t.rows;
  }
  return t;
}

}  // namespace rbs::rulebase
