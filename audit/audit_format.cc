// Text, JSON and HTML renderings of the rule-base audit.
#include <cstdio>

#include "audit/base_audit.h"
#include "audit/format_util.h"
#include "json/json.h"
#include "audit/mistake_class.h"
#include "audit/report.h"

namespace rbs::audit {

using solver::Result;

namespace {

using detail::Join;
using detail::JsonStrings;

std::string Fp(const FalsePositiveResult& fp) {
  if (fp.skipped) return "-";
  return std::to_string(fp.forbidden) + "/" + std::to_string(fp.checked);
}

std::string Redundancy(const solver::CheckResult& c) {
  if (c.result == Result::kFail) return "implied by " + Join(c.rules);
  if (c.result == Result::kUnknown) return "unknown";
  return "no";
}

std::string Html(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string ClassName(const ClassSummary& c) {
  return c.mistake_class.empty() ? "(unexplained)" : c.mistake_class;
}

// A step plot of the number of rules after each addition, as inline SVG.
std::string OverTimeSvg(const std::vector<std::pair<std::string, int>>& points) {
  const int w = 640, h = 220, pad = 40;
  std::string s = "<svg xmlns='http://www.w3.org/2000/svg' width='" + std::to_string(w) +
                  "' height='" + std::to_string(h) + "' role='img' aria-label='rules over time'>";
  s += "<rect width='100%' height='100%' fill='#fff'/>";
  const int n = static_cast<int>(points.size());
  const int top = points.empty() ? 1 : std::max(1, points.back().second);
  auto x = [&](int i) { return pad + (n <= 1 ? 0 : (w - 2 * pad) * i / (n - 1)); };
  auto y = [&](int v) { return h - pad - (h - 2 * pad) * v / top; };
  s += "<line x1='" + std::to_string(pad) + "' y1='" + std::to_string(h - pad) + "' x2='" +
       std::to_string(w - pad) + "' y2='" + std::to_string(h - pad) + "' stroke='#444'/>";
  s += "<line x1='" + std::to_string(pad) + "' y1='" + std::to_string(pad) + "' x2='" +
       std::to_string(pad) + "' y2='" + std::to_string(h - pad) + "' stroke='#444'/>";
  std::string path;
  int prev = 0;
  for (int i = 0; i < n; ++i) {
    path += (i ? " L" : "M") + std::to_string(x(i)) + " " + std::to_string(y(prev)) + " L" +
            std::to_string(x(i)) + " " + std::to_string(y(points[i].second));
    prev = points[i].second;
  }
  if (!path.empty()) s += "<path d='" + path + "' fill='none' stroke='#1f77b4' stroke-width='2'/>";
  s += "<text x='" + std::to_string(pad - 6) + "' y='" + std::to_string(pad + 4) +
       "' font-size='11' text-anchor='end'>" + std::to_string(top) + "</text>";
  s += "<text x='" + std::to_string(pad - 6) + "' y='" + std::to_string(h - pad + 4) +
       "' font-size='11' text-anchor='end'>0</text>";
  if (n > 0) {
    s += "<text x='" + std::to_string(pad) + "' y='" + std::to_string(h - pad + 16) +
         "' font-size='11'>" + Html(points.front().first) + "</text>";
    s += "<text x='" + std::to_string(w - pad) + "' y='" + std::to_string(h - pad + 16) +
         "' font-size='11' text-anchor='end'>" + Html(points.back().first) + "</text>";
  }
  s += "<text x='" + std::to_string(w / 2) +
       "' y='16' font-size='13' text-anchor='middle'>"
       "active rules over time</text></svg>";
  return s;
}

}  // namespace

std::string AuditText(const BaseAudit& a, const rulebase::Schema& schema) {
  std::string s;
  char b[512];
  std::snprintf(b, sizeof b, "%-28s %-22s %-18s %-10s %-8s %-20s %8s %12s  %s\n", "rule", "actions",
                "class", "author", "incident", "added", "firings", "false_pos", "redundant");
  s += b;
  for (const auto& r : a.rules) {
    std::snprintf(b, sizeof b, "%-28s %-22s %-18s %-10s %-8s %-20s %8lld %12s  %s\n",
                  r.rule.name.c_str(), detail::ActionNames(schema, r.rule.actions, ",").c_str(),
                  r.rule.mistake_class.c_str(), r.meta.author.c_str(),
                  r.meta.incident ? std::to_string(*r.meta.incident).c_str() : "-",
                  r.meta.added.c_str(), static_cast<long long>(r.meta.firings),
                  Fp(r.false_positives).c_str(), Redundancy(r.redundant).c_str());
    s += b;
  }
  s += "\n" + std::to_string(a.rules.size()) + " active rules; could be retired together: " +
       (a.retirable.empty() ? "none" : Join(a.retirable)) + "\n";
  s += "deadlock: ";
  if (a.deadlock.check.result == Result::kFail && a.deadlock.witness) {
    s += "some state leaves no action allowed:\n  witness " +
         ObservationJson(schema, a.deadlock.witness->observation) + "\n  fired:";
    for (size_t i = 0; i < a.deadlock.witness->fired.size(); ++i) {
      s += " " + schema.actions()[i] + "<-" + a.deadlock.witness->fired[i];
    }
    s += "\n";
  } else if (a.deadlock.check.result == Result::kPass) {
    s += "none (every state leaves some action allowed)\n";
  } else {
    s += std::string(solver::ResultName(a.deadlock.check.result)) + " " + a.deadlock.check.reason +
         "\n";
  }
  s += "\nincidents by mistake class:\n";
  for (const auto& c : a.classes) {
    std::snprintf(b, sizeof b, "  %-20s %5d  %s\n", ClassName(c).c_str(), c.incidents,
                  c.rules.empty() ? "" : ("explained by " + Join(c.rules)).c_str());
    s += b;
  }
  if (a.classes.empty()) s += "  (no incidents)\n";
  s += "\nrules over time:";
  for (const auto& [t, n] : a.over_time) s += " " + (t.empty() ? "?" : t) + ":" + std::to_string(n);
  s += "\nZ3 " + a.limits.z3_version + ", rlimit " + std::to_string(a.limits.rlimit) + "\n";
  return s;
}

std::string AuditJson(const BaseAudit& a, const rulebase::Schema& schema) {
  std::string s = "{\"rules\": [";
  for (size_t i = 0; i < a.rules.size(); ++i) {
    const auto& r = a.rules[i];
    std::vector<std::string> actions;
    for (int x : r.rule.actions) actions.push_back(schema.actions()[x]);
    s += std::string(i ? ",\n  " : "\n  ") + "{\"name\": " + json::Quote(r.rule.name) +
         ", \"actions\": " + JsonStrings(actions) +
         ", \"class\": " + json::Quote(r.rule.mistake_class) +
         ", \"author\": " + json::Quote(r.meta.author) +
         ", \"incident\": " + (r.meta.incident ? std::to_string(*r.meta.incident) : "null") +
         ", \"added\": " + json::Quote(r.meta.added) +
         ", \"firings\": " + std::to_string(r.meta.firings) +
         ", \"forced\": " + (r.meta.forced ? "true" : "false") + ", \"false_positives\": " +
         (r.false_positives.skipped
              ? std::string("null")
              : "{\"checked\": " + std::to_string(r.false_positives.checked) +
                    ", \"forbidden\": " + std::to_string(r.false_positives.forbidden) + "}") +
         ", \"redundant\": {\"result\": " + json::Quote(solver::ResultName(r.redundant.result)) +
         ", \"implied_by\": " + JsonStrings(r.redundant.rules) + "}}";
  }
  s += "],\n \"retirable\": " + JsonStrings(a.retirable);
  s += ",\n \"deadlock\": {\"result\": " + json::Quote(solver::ResultName(a.deadlock.check.result));
  if (a.deadlock.witness) {
    s += ", \"witness\": " + ObservationJson(schema, a.deadlock.witness->observation) +
         ", \"fired\": " + JsonStrings(a.deadlock.witness->fired);
  } else {
    s += ", \"witness\": null";
  }
  s += "},\n \"incidents_by_class\": [";
  for (size_t i = 0; i < a.classes.size(); ++i) {
    const auto& c = a.classes[i];
    s += std::string(i ? ", " : "") +
         "{\"class\": " + (c.mistake_class.empty() ? "null" : json::Quote(c.mistake_class)) +
         ", \"explained\": " + (c.mistake_class.empty() ? "false" : "true") +
         ", \"incidents\": " + std::to_string(c.incidents) +
         ", \"rules\": " + JsonStrings(c.rules) + "}";
  }
  s += "],\n \"over_time\": [";
  for (size_t i = 0; i < a.over_time.size(); ++i) {
    s += std::string(i ? ", " : "") + "{\"time\": " + json::Quote(a.over_time[i].first) +
         ", \"rules\": " + std::to_string(a.over_time[i].second) + "}";
  }
  s += "],\n \"limits\": {\"z3_version\": " + json::Quote(a.limits.z3_version) +
       ", \"rlimit\": " + std::to_string(a.limits.rlimit) + "}}\n";
  return s;
}

std::string AuditHtml(const BaseAudit& a, const rulebase::Schema& schema,
                      const SvgRenderer& render) {
  std::string s =
      "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>rbs audit</title>"
      "<style>body{font-family:sans-serif;margin:2em;max-width:1200px}"
      "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;"
      "font-size:13px;text-align:left}th{background:#f3f3f3}.bad{color:#b00}.ok{color:#070}"
      "code{font-size:12px}</style></head><body>\n<h1>Rule-base audit</h1>\n";
  s += "<p>" + std::to_string(a.rules.size()) + " active rules. Z3 " + Html(a.limits.z3_version) +
       ", rlimit " + std::to_string(a.limits.rlimit) +
       ".</p>\n<h2>Rules</h2>\n<table><tr>"
       "<th>rule</th><th>actions</th><th>class</th><th>author</th><th>incident</th><th>added</th>"
       "<th>firings</th><th>false positives</th><th>redundant</th></tr>\n";
  for (const auto& r : a.rules) {
    s += "<tr><td><code>" + Html(r.rule.name) + "</code></td><td>" +
         Html(detail::ActionNames(schema, r.rule.actions, ",")) + "</td><td>" +
         Html(r.rule.mistake_class) +
         "</td><td>" + Html(r.meta.author) + "</td><td>" +
         (r.meta.incident ? std::to_string(*r.meta.incident) : "") + "</td><td>" +
         Html(r.meta.added) + "</td><td>" + std::to_string(r.meta.firings) + "</td><td>" +
         Fp(r.false_positives) + "</td><td" +
         (r.redundant.result == Result::kFail ? " class='bad'" : "") + ">" +
         Html(Redundancy(r.redundant)) + "</td></tr>\n";
  }
  s += "</table>\n<p>Could be retired together: " +
       (a.retirable.empty() ? std::string("none") : Html(Join(a.retirable))) + "</p>\n";
  s += "<h2>Deadlock</h2>\n";
  if (a.deadlock.check.result == Result::kFail && a.deadlock.witness) {
    const auto& w = *a.deadlock.witness;
    s += "<p class='bad'>Some state leaves no action allowed. Witness:</p>\n";
    if (render) s += render(w.observation) + "\n";
    s += "<table><tr><th>action</th><th>forbidden by</th></tr>";
    for (size_t i = 0; i < w.fired.size(); ++i) {
      s += "<tr><td>" + Html(schema.actions()[i]) + "</td><td><code>" + Html(w.fired[i]) +
           "</code></td></tr>";
    }
    s += "</table>\n<p><code>" + Html(ObservationJson(schema, w.observation)) + "</code></p>\n";
  } else {
    s += std::string("<p class='") + (a.deadlock.check.result == Result::kPass ? "ok" : "bad") +
         "'>" +
         (a.deadlock.check.result == Result::kPass
              ? "None: every state leaves some action allowed."
              : "Not decided (" + Html(a.deadlock.check.reason) + ").") +
         "</p>\n";
  }
  s += "<h2>Incidents by mistake class</h2>\n<table><tr><th>class</th><th>description</th>"
       "<th>incidents</th><th>explained by</th></tr>\n";
  for (const auto& c : a.classes) {
    s += "<tr><td>" + Html(ClassName(c)) + "</td><td>" +
         Html(std::string(DescribeMistakeClass(c.mistake_class))) + "</td><td>" +
         std::to_string(c.incidents) + "</td><td>" + Html(Join(c.rules)) + "</td></tr>\n";
  }
  s += "</table>\n";
  if (!a.recent.empty()) {
    s += "<h2>Recent incidents</h2>\n<p>The state before the root-cause action (before the "
         "crashing action when the incident is unexplained). <code>rbs incident show N</code> "
         "and <code>rbs incident render N</code> give the whole episode.</p>\n";
    for (const IncidentSummary& i : a.recent) {
      const std::string caption =
          "incident " + std::to_string(i.id) + ", " + i.task + ", crash at step " +
          std::to_string(i.crash_step) +
          (i.explained ? ", root cause at step " + std::to_string(i.root_cause_step) + " (" +
                             i.mistake_class + (i.rules.empty() ? "" : "; " + Join(i.rules)) +
                             ")"
                       : ", unexplained");
      s += "<figure><figcaption>" + Html(caption) + "</figcaption>";
      if (render) {
        s += render(i.observation);
      } else {
        s += "<p>(no picture for this schema)</p>";
      }
      s += "</figure>\n";
    }
  }
  s += "<h2>Rules over time</h2>\n" + OverTimeSvg(a.over_time) + "\n</body></html>\n";
  return s;
}

}  // namespace rbs::audit
