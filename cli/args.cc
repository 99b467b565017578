#include "cli/args.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace rbs::cli {
namespace {

std::string Quote(const std::string& s) { return "\"" + s + "\""; }

}  // namespace

Options::Options(std::string command, std::string summary)
    : command_(std::move(command)), summary_(std::move(summary)) {}

void Options::Flag(const std::string& name, const std::string& default_value,
                   const std::string& help) {
  specs_.push_back({name, default_value, help, false, false});
}

void Options::Required(const std::string& name, const std::string& help) {
  specs_.push_back({name, "", help, false, true});
}

void Options::Switch(const std::string& name, const std::string& help) {
  specs_.push_back({name, "", help, true, false});
}

void Options::Positional(const std::string& name, const std::string& help, bool required) {
  positional_specs_.push_back({name, help, required});
}

void Options::Epilog(const std::string& text) { epilog_ = text; }

const Options::Spec* Options::Find(const std::string& name) const {
  for (const Spec& s : specs_) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

bool Options::Parse(int argc, char** argv, int first) {
  bool only_positional = false;
  for (int i = first; i < argc; ++i) {
    std::string arg = argv[i];
    if (!only_positional && arg == "--") {
      only_positional = true;
      continue;
    }
    if (!only_positional && (arg == "--help" || arg == "-h")) {
      std::fputs(Help().c_str(), stdout);
      return false;
    }
    if (!only_positional && arg.size() > 2 && arg.rfind("--", 0) == 0) {
      std::string name = arg.substr(2);
      std::string value;
      bool has_value = false;
      if (auto eq = name.find('='); eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
        has_value = true;
      }
      const Spec* spec = Find(name);
      if (spec == nullptr) {
        throw UsageError("unknown option --" + name + " for '" + command_ + "' (see " +
                         command_ + " --help)");
      }
      if (spec->is_switch) {
        if (has_value) throw UsageError("--" + name + " takes no value, got " + Quote(value));
        values_.emplace_back(name, "1");
        continue;
      }
      if (!has_value) {
        if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
        value = argv[++i];
      }
      values_.emplace_back(name, value);
      continue;
    }
    if (!only_positional && arg.size() > 1 && arg[0] == '-' && !std::isdigit(arg[1]) &&
        arg[1] != '.') {
      throw UsageError("unknown option " + arg + " for '" + command_ + "' (see " + command_ +
                       " --help)");
    }
    if (positional_values_.size() >= positional_specs_.size()) {
      throw UsageError("unexpected argument " + Quote(arg) + " for '" + command_ + "'");
    }
    positional_values_.push_back(arg);
  }
  for (const Spec& s : specs_) {
    if (s.required && !Has(s.name)) throw UsageError("--" + s.name + " is required");
  }
  for (size_t i = positional_values_.size(); i < positional_specs_.size(); ++i) {
    if (positional_specs_[i].required) {
      throw UsageError("missing argument " + positional_specs_[i].name + " for '" + command_ +
                       "'");
    }
  }
  return true;
}

bool Options::Has(const std::string& name) const {
  for (const auto& [n, v] : values_) {
    if (n == name) return true;
  }
  return false;
}

std::string Options::Get(const std::string& name) const {
  const Spec* spec = Find(name);
  if (spec == nullptr) throw std::logic_error("Options::Get: undeclared option --" + name);
  // The last occurrence wins, as in most tools.
  for (auto it = values_.rbegin(); it != values_.rend(); ++it) {
    if (it->first == name) return it->second;
  }
  return spec->default_value;
}

std::int64_t Options::GetInt(const std::string& name, std::int64_t min, std::int64_t max) const {
  const std::string text = Get(name);
  std::int64_t value = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  const bool parsed = ec == std::errc() && ptr == text.data() + text.size() && !text.empty();
  if (!parsed || value < min || value > max) {
    std::ostringstream msg;
    msg << "--" << name << " must be an integer";
    if (min == 1 && max == INT64_MAX) {
      msg.str("");
      msg << "--" << name << " must be a positive integer";
    } else if (min == 0 && max == INT64_MAX) {
      msg.str("");
      msg << "--" << name << " must be a non-negative integer";
    } else {
      msg << " in [" << min << ", " << max << "]";
    }
    msg << ", got " << Quote(text);
    throw UsageError(msg.str());
  }
  return value;
}

std::uint64_t Options::GetSeed(const std::string& name) const {
  const std::string text = Get(name);
  std::uint64_t value = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || ptr != text.data() + text.size() || text.empty()) {
    throw UsageError("--" + name + " must be an unsigned 64-bit integer, got " + Quote(text));
  }
  return value;
}

double Options::GetDouble(const std::string& name, double min, double max) const {
  const std::string text = Get(name);
  double value = 0.0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || ptr != text.data() + text.size() || text.empty() ||
      !std::isfinite(value) || value < min || value > max) {
    std::ostringstream msg;
    msg << "--" << name << " must be a number in [" << min << ", " << max << "], got "
        << Quote(text);
    throw UsageError(msg.str());
  }
  return value;
}

std::string Options::GetChoice(const std::string& name,
                               const std::vector<std::string>& choices) const {
  const std::string value = Get(name);
  std::string list;
  for (const std::string& c : choices) {
    if (c == value) return value;
    list += (list.empty() ? "" : ", ") + c;
  }
  throw UsageError("--" + name + " must be one of " + list + "; got " + Quote(value));
}

std::string Options::Positional(int index) const {
  if (index < 0 || index >= static_cast<int>(positional_values_.size())) return "";
  return positional_values_[index];
}

std::string Options::Help() const {
  std::ostringstream out;
  out << command_ << ": " << summary_ << "\n\nusage: " << command_;
  if (!specs_.empty()) out << " [options]";
  for (const PositionalSpec& p : positional_specs_) {
    out << (p.required ? " " : " [") << p.name << (p.required ? "" : "]");
  }
  out << "\n";
  if (!positional_specs_.empty()) {
    out << "\narguments:\n";
    for (const PositionalSpec& p : positional_specs_) {
      out << "  " << p.name << std::string(p.name.size() < 22 ? 22 - p.name.size() : 1, ' ')
          << p.help << "\n";
    }
  }
  out << "\noptions:                default    meaning\n";
  auto row = [&out](const std::string& left, const std::string& def, const std::string& help) {
    out << "  " << left << std::string(left.size() < 22 ? 22 - left.size() : 1, ' ') << def
        << std::string(def.size() < 11 ? 11 - def.size() : 1, ' ') << help << "\n";
  };
  for (const Spec& s : specs_) {
    const std::string left = "--" + s.name + (s.is_switch ? "" : " V");
    const std::string def = s.is_switch ? "off" : (s.required ? "required" : s.default_value);
    row(left, def.empty() ? "-" : def, s.help);
  }
  row("--help", "", "show this help");
  if (!epilog_.empty()) out << "\n" << epilog_ << "\n";
  return out.str();
}

int RunGroup(const std::string& command, const std::vector<Subcommand>& subcommands,
             const std::string& notes, int argc, char** argv) {
  const std::string sub = argc >= 2 ? argv[1] : "";
  std::string names;
  for (const Subcommand& c : subcommands) {
    if (c.name == sub) return c.run(argc, argv);
    names += (names.empty() ? "" : ", ") + c.name;
  }
  if (sub == "--help" || sub == "-h") {
    std::string alts;
    for (const Subcommand& c : subcommands) alts += (alts.empty() ? "" : "|") + c.name;
    std::printf("usage: %s <%s> [options]   (--help on each)\n\nsubcommands:\n", command.c_str(),
                alts.c_str());
    for (const Subcommand& c : subcommands) {
      const std::string head = c.name + (c.usage.empty() ? "" : " " + c.usage);
      std::printf("  %-16s %s\n", head.c_str(), c.summary.c_str());
    }
    if (!notes.empty()) std::printf("\n%s", notes.c_str());
    return kOk;
  }
  throw UsageError(sub.empty() ? command + " needs a subcommand: " + names
                               : "unknown subcommand '" + command.substr(command.find(' ') + 1) +
                                     " " + sub + "' (" + names + ")");
}

}  // namespace rbs::cli
