#include "cli/ego_frame_table.h"

#include <cmath>
#include <cstdio>
#include <numbers>

namespace rbs::cli {
namespace {

constexpr double kLaneWidth = 4.0;  // m, LANE_W of examples/rules/highway.rules

int Index(const rulebase::Schema& schema, const std::string& name) {
  return schema.FlatIndex(name);
}

std::string LaneOf(double lat) {
  const long band = std::lround(lat / kLaneWidth);  // 0: the ego's lane, -1: left, +1: right
  if (band == 0) return "same";
  const std::string side = band < 0 ? "left" : "right";
  const long n = band < 0 ? -band : band;
  return n == 1 ? side : std::to_string(n) + " " + side;
}

}  // namespace

bool HasEgoFrame(const rulebase::Schema& schema) {
  for (const char* f : {"ego.x", "ego.y", "ego.vx", "ego.vy", "ego.cos_h", "ego.sin_h",
                        "vehicles.0.present", "vehicles.0.x", "vehicles.0.y", "obstacles.0.present",
                        "obstacles.0.x", "obstacles.0.y"}) {
    if (Index(schema, f) < 0) return false;
  }
  return true;
}

std::string EgoFrameTable(const rulebase::Schema& schema, std::span<const double> obs) {
  const auto at = [&](const std::string& name) {
    const int i = Index(schema, name);
    return i < 0 ? 0.0 : obs[static_cast<std::size_t>(i)];
  };
  const double c = at("ego.cos_h"), s = at("ego.sin_h");
  const double ego_heading = std::atan2(s, c) * 180 / std::numbers::pi;
  char line[256];
  std::snprintf(line, sizeof line,
                "ego: speed %.1f m/s along its heading, heading %.1f deg, at x %.1f m, y %.1f m "
                "(world)\n",
                at("ego.vx") * c + at("ego.vy") * s, ego_heading, at("ego.x"), at("ego.y"));
  std::string out = line;
  std::snprintf(line, sizeof line, "  %-12s %-8s %8s %8s %10s %10s %9s\n", "object", "lane",
                "lon m", "lat m", "rel.lon", "rel.lat", "heading");
  out += line;
  std::snprintf(line, sizeof line, "  %-12s %-8s %8s %8s %10s %10s %9s\n", "", "", "(ahead)",
                "(right)", "m/s", "m/s", "deg");
  out += line;
  int shown = 0;
  for (const std::string group : {"vehicles", "obstacles"}) {
    for (int k = 0;; ++k) {
      const std::string p = group + "." + std::to_string(k) + ".";
      if (Index(schema, p + "present") < 0) break;
      if (at(p + "present") < 0.5) continue;
      ++shown;
      const double x = at(p + "x"), y = at(p + "y");
      const double lon = x * c + y * s, lat = y * c - x * s;
      std::snprintf(line, sizeof line, "  %-12s %-8s %8.1f %8.1f", (group + "." +
                    std::to_string(k)).c_str(), LaneOf(lat).c_str(), lon, lat);
      out += line;
      if (Index(schema, p + "vx") >= 0) {
        const double vx = at(p + "vx"), vy = at(p + "vy");
        const double hc = at(p + "cos_h"), hs = at(p + "sin_h");
        const double dh = std::atan2(hs * c - hc * s, hc * c + hs * s) * 180 / std::numbers::pi;
        std::snprintf(line, sizeof line, " %10.1f %10.1f %9.1f\n", vx * c + vy * s,
                      vy * c - vx * s, dh);
        out += line;
      } else {
        out += "          -          -         -\n";
      }
    }
  }
  if (shown == 0) out += "  (no vehicle or obstacle in view)\n";
  std::string lanes = "lanes beside:";
  lanes += at("lane_left_exists") > 0.5 ? " left" : "";
  lanes += at("lane_right_exists") > 0.5 ? " right" : "";
  if (lanes == "lanes beside:") lanes += " none";
  return out + lanes + "\n";
}

std::string NonZeroFeatures(const rulebase::Schema& schema, std::span<const double> obs) {
  std::string out;
  for (int i = 0; i < schema.size(); ++i) {
    const double v = obs[static_cast<std::size_t>(i)];
    if (v == 0) continue;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    out += (out.empty() ? "" : " ") + schema.flat()[static_cast<std::size_t>(i)].name + "=" + buf;
  }
  return out;
}

}  // namespace rbs::cli
