#include "experiment/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "experiment/grid.h"
#include "experiment/summary.h"

namespace rbs::experiment {
namespace {

namespace fs = std::filesystem;

// Okabe-Ito colours, ordered so that neighbours differ in lightness; with a dash pattern and a
// marker each, the lines stay apart in grey.
const char* const kColours[] = {"#000000", "#E69F00", "#0072B2", "#009E73",
                                "#D55E00", "#56B4E9", "#CC79A7", "#999999"};
const char* const kDashes[] = {"1", "2", "3", "4", "5", "(12,4,2,4)", "(2,6)", "(20,6)"};
const int kPoints[] = {7, 5, 9, 13, 4, 6, 8, 12};

std::string LineStyle(int i, int point_interval) {
  const int k = i % 8;
  return std::string("lc rgb \"") + kColours[k] + "\" dt " + kDashes[k] + " pt " +
         std::to_string(kPoints[k]) + " pi " + std::to_string(point_interval) + " ps 0.9 lw 1.8";
}

// A gnuplot string literal (single quotes; a quote is doubled).
std::string Q(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::trunc);
  f << text;
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path);
}

// One index block per curve: x mean lo hi (rows where no seed has a value are left out).
std::string CurveBlocks(const std::vector<std::pair<std::string, Curve>>& curves) {
  std::ostringstream o;
  for (const auto& [label, c] : curves) {
    o << "# " << label << "\n";
    bool any = false;
    for (size_t i = 0; i < c.x.size(); ++i) {
      if (c.n[i] == 0) continue;
      any = true;
      o << Num(c.x[i]) << " " << Num(c.mean[i]) << " " << Num(c.mean[i] - c.se[i]) << " "
        << Num(c.mean[i] + c.se[i]) << "\n";
    }
    if (!any) o << Num(c.x.empty() ? 0 : c.x.back()) << " NaN NaN NaN\n";
    o << "\n\n";
  }
  return o.str();
}

// The plot command for the blocks of `file`: bands first, then the lines. Titles only when
// `titles` (the panel that carries the legend).
std::string PlotCurves(const std::string& file, const std::vector<std::string>& labels,
                       const std::vector<int>& styles, bool titles, int point_interval) {
  std::string cmd = "plot ";
  for (size_t i = 0; i < labels.size(); ++i) {
    cmd += Q(file) + " index " + std::to_string(i) +
           " using ($1/1000):3:4 with filledcurves lc rgb \"" + kColours[styles[i] % 8] +
           "\" fs transparent solid 0.18 noborder notitle, ";
  }
  for (size_t i = 0; i < labels.size(); ++i) {
    cmd += Q(file) + " index " + std::to_string(i) + " using ($1/1000):2 with linespoints " +
           LineStyle(styles[i], point_interval) + " " +
           (titles ? "title " + Q(labels[i]) : std::string("notitle")) +
           (i + 1 < labels.size() ? ", " : "\n");
  }
  return cmd;
}

// A whole script: the same body drawn into a PNG and an SVG.
std::string Script(const std::string& base, int width, int height, const std::string& body) {
  const std::string size = std::to_string(width) + "," + std::to_string(height);
  return "set terminal pngcairo noenhanced size " + size + " font 'Sans,11'\nset output " +
         Q(base + ".png") + "\n" + body + "unset multiplot\nset output\n" +
         "set terminal svg noenhanced size " + size +
         " dynamic font 'Sans,11' background rgb 'white'\nset output " + Q(base + ".svg") + "\n" +
         body + "unset multiplot\nset output\n";
}

// Panels placed by hand (screen coordinates), so that the legend can take a strip of its own
// across the whole figure below them.
struct Panels {
  int rows = 1, cols = 1;
  double left = 0.06, right = 0.99, bottom = 0.2, top = 0.86, hgap = 0.07, vgap = 0.1;

  std::string At(int row, int col) const {
    const double w = (right - left - hgap * (cols - 1)) / cols;
    const double h = (top - bottom - vgap * (rows - 1)) / rows;
    const double l = left + col * (w + hgap), t = top - row * (h + vgap);
    return "set lmargin at screen " + Num(l) + "\nset rmargin at screen " + Num(l + w) +
           "\nset tmargin at screen " + Num(t) + "\nset bmargin at screen " + Num(t - h) + "\n";
  }
};

// A plot of nothing but the legend, in the strip [0, height] at the bottom.
std::string LegendStrip(const std::vector<std::string>& labels, const std::vector<int>& styles,
                        double height) {
  std::string s = "set lmargin at screen 0.01\nset rmargin at screen 0.99\n"
                  "set bmargin at screen 0\nset tmargin at screen " + Num(height) +
                  "\nunset border\nunset xtics\nunset ytics\nunset xlabel\nunset ylabel\n"
                  "unset title\nunset grid\nset xrange [0:1]\nset yrange [0:1]\n"
                  "set key center center horizontal maxrows 1 samplen 5 width 2\nplot ";
  for (size_t i = 0; i < labels.size(); ++i) {
    s += "NaN with linespoints " + LineStyle(styles[i], 1) + " title " + Q(labels[i]) +
         (i + 1 < labels.size() ? ", " : "\n");
  }
  return s;
}

std::string Axes(std::int64_t max_step, const std::string& xlabel, const std::string& ylabel) {
  return "set xrange [0:" + Num(static_cast<double>(max_step) / 1000) + "]\nset xlabel " +
         Q(xlabel + " (thousands)") + "\nset ylabel " + Q(ylabel) +
         "\nset grid lc rgb '#dddddd'\n";
}

struct Figure {
  std::string name, body;
  int width = 0, height = 0;
};

std::vector<std::string> Labels(const std::vector<Group>& groups) {
  std::vector<std::string> out;
  for (const Group& g : groups) {
    out.push_back(g.label + " (n=" + std::to_string(g.runs.size()) + ")");
  }
  return out;
}

std::vector<int> Styles(size_t n) {
  std::vector<int> s(n);
  for (size_t i = 0; i < n; ++i) s[i] = static_cast<int>(i);
  return s;
}

Figure Figure5(const std::vector<Group>& groups, const PlotOptions& o, const std::string& data) {
  const std::vector<std::string> tasks = Tasks(groups);
  const std::int64_t max_step = MaxSteps(groups);
  const std::vector<double> x = StepGrid(max_step, o.points);
  const std::vector<std::string> labels = Labels(groups);
  const std::vector<int> styles = Styles(groups.size());
  const int pi = std::max(1, o.points / 8);
  std::ostringstream body;
  const Panels grid{.rows = 2, .cols = static_cast<int>(tasks.size()), .left = 0.045,
                    .right = 0.995, .bottom = 0.15, .top = 0.9, .hgap = 0.03, .vgap = 0.12};
  body << "reset\nset multiplot title "
       << Q("Single agent (figure 5): mean over seeds +- 1 standard error, moving average over " +
            std::to_string(o.window) + " episodes of the task")
       << "\nunset key\n";
  for (int row = 0; row < 2; ++row) {
    for (size_t t = 0; t < tasks.size(); ++t) {
      const Quantity q = row == 0 ? Quantity::kReturn : Quantity::kMistakeRate;
      std::vector<std::pair<std::string, Curve>> curves;
      for (const Group& g : groups) {
        curves.push_back({g.label, GroupCurve(g, tasks[t], q, x, o.window)});
      }
      const std::string file =
          data + "/figure5_" + tasks[t] + (row == 0 ? "_return" : "_mistakes") + ".dat";
      WriteFile(file, CurveBlocks(curves));
      body << grid.At(row, static_cast<int>(t)) << "set title " << Q(tasks[t]) << "\n"
           << Axes(max_step, "training steps",
                   t > 0 ? "" : row == 0 ? "episodic return (reward per episode)"
                                         : "mistake rate (collisions per episode)");
      body << (row == 1 ? "set yrange [0:1]\n" : "set yrange [*:*]\n");
      body << PlotCurves(file, labels, styles, false, pi);
    }
  }
  body << LegendStrip(labels, styles, 0.06);
  return {"figure5", body.str(), std::max(900, 330 * static_cast<int>(tasks.size())), 820};
}

Figure Cumulative(const std::vector<Group>& groups, const PlotOptions& o,
                  const std::string& data) {
  const std::int64_t max_step = MaxSteps(groups);
  const std::vector<double> x = StepGrid(max_step, o.points);
  const int pi = std::max(1, o.points / 8);
  std::vector<Group> rule_groups;
  std::vector<int> rule_styles;
  for (size_t i = 0; i < groups.size(); ++i) {
    if (groups[i].runs.front()->algo == "ppo-rs") {
      rule_groups.push_back(groups[i]);
      rule_styles.push_back(static_cast<int>(i));
    }
  }
  std::ostringstream body;
  const Panels grid{.rows = 1, .cols = rule_groups.empty() ? 1 : 2, .left = 0.07, .right = 0.99,
                    .bottom = 0.22, .top = 0.86, .hgap = 0.08};
  body << "reset\nset multiplot title "
       << Q("Single agent: cumulative mistakes and rules, mean over seeds +- 1 standard error")
       << "\nunset key\n";
  std::vector<std::pair<std::string, Curve>> curves;
  for (const Group& g : groups) {
    curves.push_back({g.label, GroupCurve(g, "", Quantity::kCumulativeMistakes, x, o.window)});
  }
  WriteFile(data + "/cumulative_mistakes.dat", CurveBlocks(curves));
  body << grid.At(0, 0) << "set title 'cumulative mistakes (all tasks)'\n"
       << Axes(max_step, "training steps", "collisions so far");
  body << PlotCurves(data + "/cumulative_mistakes.dat", Labels(groups), Styles(groups.size()),
                     false, pi);
  if (!rule_groups.empty()) {
    curves.clear();
    for (const Group& g : rule_groups) {
      curves.push_back({g.label, GroupCurve(g, "", Quantity::kRules, x, o.window)});
    }
    WriteFile(data + "/rules.dat", CurveBlocks(curves));
    body << grid.At(0, 1) << "set title 'active rules (rule-based shield)'\n"
         << Axes(max_step, "training steps", "rules in the rule base")
         << PlotCurves(data + "/rules.dat", Labels(rule_groups), rule_styles, false, pi);
  }
  body << LegendStrip(Labels(groups), Styles(groups.size()), 0.08);
  return {"cumulative", body.str(), 1400, 560};
}

Figure Figure6(const std::vector<Group>& groups, const PlotOptions& o, const std::string& data) {
  const std::int64_t max_step = MaxSteps(groups);
  const std::vector<double> x = StepGrid(max_step, o.points);
  const int pi = std::max(1, o.points / 8);
  int agents = groups.front().runs.front()->agents;
  std::ostringstream body;
  const Panels grid{.rows = 1, .cols = 3, .left = 0.06, .right = 0.99, .bottom = 0.22, .top = 0.85,
                    .hgap = 0.07};
  body << "reset\nset multiplot title "
       << Q("Multi agent (figure 6): " + std::to_string(agents) +
            " agents, mean over seeds +- 1 standard error, moving average over " +
            std::to_string(o.window) + " episodes per agent")
       << "\nunset key\n";
  const struct {
    Quantity q;
    const char *file, *title, *ylabel;
  } panels[] = {
      {Quantity::kReturn, "figure6_return.dat", "sum of the agents' returns",
       "sum of episodic returns (reward per episode)"},
      {Quantity::kMistakeRate, "figure6_mistakes.dat", "joint mistake rate",
       "mistake rate (collisions per episode)"},
      {Quantity::kCumulativeMistakes, "figure6_cumulative.dat", "cumulative mistakes (all agents)",
       "collisions so far (log scale)"},
  };
  int col = 0;
  for (const auto& p : panels) {
    std::vector<std::pair<std::string, Curve>> curves;
    for (const Group& g : groups) curves.push_back({g.label, GroupCurve(g, "", p.q, x, o.window)});
    WriteFile(data + "/" + p.file, CurveBlocks(curves));
    body << grid.At(0, col++) << "set title " << Q(p.title) << "\n"
         << Axes(max_step, "training steps per agent", p.ylabel);
    body << (p.q == Quantity::kMistakeRate ? "set yrange [0:1]\n" : "set yrange [*:*]\n");
    // No shield makes ten times the mistakes of either rule shield: a log axis keeps the two
    // shields apart.
    if (p.q == Quantity::kCumulativeMistakes) body << "set logscale y\nset yrange [1:*]\n";
    body << PlotCurves(data + "/" + p.file, Labels(groups), Styles(groups.size()), false, pi);
    if (p.q == Quantity::kCumulativeMistakes) body << "unset logscale y\n";
  }
  body << LegendStrip(Labels(groups), Styles(groups.size()), 0.08);
  return {"figure6", body.str(), 1500, 520};
}

// Bars of `counts`, largest first.
std::string Bars(const std::string& file, std::vector<std::pair<std::string, double>> counts,
                 const std::string& title, const std::string& ylabel, const char* colour) {
  std::stable_sort(counts.begin(), counts.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  std::ostringstream d;
  for (const auto& [name, v] : counts) d << "\"" << name << "\" " << Num(v) << "\n";
  WriteFile(file, d.str());
  return "set title " + Q(title) + "\nset ylabel " + Q(ylabel) +
         "\nset xlabel ''\nset style data histograms\nset style histogram clustered gap 1\n"
         "set style fill solid 0.75 border rgb 'black'\nset boxwidth 0.8\nset yrange [0:*]\n"
         "set offsets 0,0,graph 0.05,0\n"
         "set xtics rotate by 45 right font ',9' nomirror\nset grid ytics lc rgb '#dddddd'\n"
         "unset key\nplot " + Q(file) + " using 2:xtic(1) lc rgb '" + colour + "' notitle\n";
}

Figure Figure3(const std::vector<const RunData*>& runs, const std::string& data) {
  std::map<std::string, double> classes, blocks;
  for (const RunData* r : runs) {
    for (const auto& [c, n] : r->incidents_by_class) classes[c] += n;
    for (const auto& [rule, n] : r->rule_blocks) blocks[rule] += static_cast<double>(n);
  }
  const std::string n = std::to_string(runs.size()) + " PPO-RS run" + (runs.size() == 1 ? "" : "s");
  std::ostringstream body;
  const Panels grid{.rows = 1, .cols = 2, .left = 0.07, .right = 0.99, .bottom = 0.3, .top = 0.86,
                    .hgap = 0.08};
  body << "reset\nset multiplot title "
       << Q("Mistake classes and rule activations (figure 3), summed over " + n) << "\n";
  body << grid.At(0, 0) << Bars(data + "/figure3_classes.dat", {classes.begin(), classes.end()},
               "mistakes per class (the analyst's incidents)", "collisions (incidents)",
               "#0072B2");
  body << grid.At(0, 1) << Bars(data + "/figure3_rules.dat", {blocks.begin(), blocks.end()},
               "rule activations per rule", "actions forbidden (times)", "#E69F00");
  return {"figure3", body.str(), 1500, 620};
}

void Draw(const Figure& f, const PlotOptions& o, PlotReport* report) {
  const std::string base = o.out_dir + "/" + f.name;
  const std::string script = o.out_dir + "/data/" + f.name + ".gp";
  WriteFile(script, Script(base, f.width, f.height, f.body));
  const std::string log = o.out_dir + "/gnuplot.log";
  const std::string cmd = ShellQuote(o.gnuplot) + " " + ShellQuote(script) + " >>" +
                          ShellQuote(log) + " 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    throw std::runtime_error("gnuplot failed on " + script + " (see " + log + ")");
  }
  report->files.push_back(base + ".png");
  report->files.push_back(base + ".svg");
}

}  // namespace

PlotReport MakePlots(const std::vector<RunData>& runs, const PlotOptions& o) {
  const std::string probe = "command -v " + ShellQuote(o.gnuplot) + " >/dev/null 2>&1";
  if (std::system(probe.c_str()) != 0) {
    throw InputError("gnuplot was not found (\"" + o.gnuplot +
                     "\"); install it with scripts/install-deps.sh (Debian: gnuplot-nox)");
  }
  // A program that is there but is no working gnuplot (--gnuplot /bin/false) is the user's
  // input, found before anything is written: `PROG --version` must answer "gnuplot ...".
  {
    std::string answer;
    const std::string cmd = ShellQuote(o.gnuplot) + " --version 2>&1";
    int status = -1;
    if (std::FILE* p = popen(cmd.c_str(), "r")) {
      char buf[256];
      while (std::fgets(buf, sizeof buf, p) != nullptr) {
        if (answer.size() < 4096) answer += buf;
      }
      status = pclose(p);
    }
    if (status != 0 || answer.rfind("gnuplot", 0) != 0) {
      std::string first = answer.substr(0, answer.find('\n'));
      if (first.size() > 80) first = first.substr(0, 77) + "...";
      throw InputError("--gnuplot " + o.gnuplot + ": not a working gnuplot (\"" + o.gnuplot +
                       " --version\" " +
                       (status != 0 ? "failed" : "answered \"" + first + "\"") +
                       "; expected \"gnuplot 5...\"); nothing was written");
    }
  }
  std::error_code ec;
  fs::create_directories(o.out_dir + "/data", ec);
  if (ec) throw InputError("cannot create \"" + o.out_dir + "/data\": " + ec.message());
  fs::remove(o.out_dir + "/gnuplot.log", ec);
  PlotReport report;
  const std::string data = o.out_dir + "/data";
  const std::vector<Group> single = GroupRuns(runs, false);
  const std::vector<Group> multi = GroupRuns(runs, true);
  if (!single.empty()) {
    Draw(Figure5(single, o, data), o, &report);
    Draw(Cumulative(single, o, data), o, &report);
  } else {
    report.notes.push_back("figure 5 and the cumulative plot: no single-agent run");
  }
  if (!multi.empty()) {
    Draw(Figure6(multi, o, data), o, &report);
  } else {
    report.notes.push_back("figure 6: no multi-agent run");
  }
  std::vector<const RunData*> rule_runs;
  for (const RunData& r : runs) {
    if (r.algo == "ppo-rs" && r.agents == 1) rule_runs.push_back(&r);
  }
  if (rule_runs.empty()) {
    for (const RunData& r : runs) {
      if (r.algo == "ppo-rs") rule_runs.push_back(&r);
    }
  }
  bool has_classes = false;
  for (const RunData* r : rule_runs) has_classes |= !r->incidents_by_class.empty();
  if (has_classes) {
    Draw(Figure3(rule_runs, data), o, &report);
  } else {
    report.notes.push_back("figure 3: no PPO-RS run with incidents in its mae.log");
  }
  const std::string summary = o.out_dir + "/summary.md";
  WriteFile(summary, SummaryMarkdown(runs, o.window, o.points));
  report.files.push_back(summary);
  return report;
}

}  // namespace rbs::experiment
