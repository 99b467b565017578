#include "sim/render.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "sim/collision.h"
#include "sim/observation.h"

namespace rbs::sim {
namespace {

struct View {
  double x0, y0, x1, y1, scale;
  double W() const { return (x1 - x0) * scale; }
  double H() const { return (y1 - y0) * scale; }
  double X(double x) const { return (x - x0) * scale; }
  double Y(double y) const { return (y - y0) * scale; }
};

std::string F(const char* fmt, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, a);
  return buf;
}

View MakeView(const World& w, const RenderOptions& o) {
  const Vec2 c = w.ego().position;
  const double half = o.view_length / 2;
  double ylo = 1e300, yhi = -1e300;
  const RoadNetwork& net = w.road().network();
  for (int l = 0; l < net.LaneCount(); ++l) {
    const Lane& lane = net.lane(l);
    const int n = std::max(2, static_cast<int>(lane.length() / 2));
    for (int k = 0; k <= n; ++k) {
      const Vec2 p = lane.Position(lane.length() * k / n, 0);
      if (std::fabs(p.x - c.x) > half || std::fabs(p.y - c.y) > half) continue;
      ylo = std::min(ylo, p.y);
      yhi = std::max(yhi, p.y);
    }
  }
  if (ylo > yhi) ylo = yhi = c.y;
  ylo = std::max(ylo - 8, c.y - half);
  yhi = std::min(yhi + 8, c.y + half);
  return {c.x - half, ylo, c.x + half, yhi, o.scale};
}

std::string Lanes(const World& w, const View& v) {
  std::string s;
  const RoadNetwork& net = w.road().network();
  for (int pass = 0; pass < 2; ++pass) {  // all surfaces first, then all edges
  for (int l = 0; l < net.LaneCount(); ++l) {
    const Lane& lane = net.lane(l);
    const int n = lane.kind() == LaneKind::kStraight ? 1 : std::max(8, int(lane.length() / 2));
    for (int side = -1; side <= 1; ++side) {
      if ((side == 0) != (pass == 0)) continue;
      std::string pts;
      for (int k = 0; k <= n; ++k) {
        const Vec2 p = lane.Position(lane.length() * k / n, side * lane.width() / 2);
        pts += F("%.1f", v.X(p.x)) + "," + F("%.1f", v.Y(p.y)) + " ";
      }
      if (side == 0) {
        s += "<polyline points=\"" + pts + "\" fill=\"none\" stroke=\"#d8d8d8\" stroke-width=\"" +
             F("%.1f", lane.width() * v.scale) + "\"/>\n";
      } else {
        s += "<polyline points=\"" + pts +
             "\" fill=\"none\" stroke=\"#ffffff\" stroke-width=\"1\" stroke-dasharray=\"6,6\"/>\n";
      }
    }
  }
  }
  return s;
}

std::string Car(const Vehicle& car, const View& v, bool is_ego, bool labels) {
  const auto c = RectangleCorners(car.position, car.length, car.width, car.heading);
  std::string pts;
  for (const Vec2& p : c) pts += F("%.1f", v.X(p.x)) + "," + F("%.1f", v.Y(p.y)) + " ";
  const char* fill = car.is_obstacle() ? "#777777"
                     : car.crashed     ? "#e03030"
                     : is_ego          ? "#2f7de1"
                                       : "#f0b030";
  std::string s = "<polygon points=\"" + pts + "\" fill=\"" + fill +
                  "\" stroke=\"#222\" stroke-width=\"" + (is_ego ? "2" : "0.8") + "\"/>\n";
  if (!car.is_obstacle()) {
    const Vec2 nose = car.position + (car.length / 2) * car.direction();
    const Vec2 tip = nose + 1.5 * car.direction();
    s += "<line x1=\"" + F("%.1f", v.X(nose.x)) + "\" y1=\"" + F("%.1f", v.Y(nose.y)) +
         "\" x2=\"" + F("%.1f", v.X(tip.x)) + "\" y2=\"" + F("%.1f", v.Y(tip.y)) +
         "\" stroke=\"#222\" stroke-width=\"1.5\"/>\n";
  }
  if (car.crashed) {
    s += "<line x1=\"" + F("%.1f", v.X(c[0].x)) + "\" y1=\"" + F("%.1f", v.Y(c[0].y)) +
         "\" x2=\"" + F("%.1f", v.X(c[2].x)) + "\" y2=\"" + F("%.1f", v.Y(c[2].y)) +
         "\" stroke=\"#000\" stroke-width=\"1.5\"/>\n<line x1=\"" + F("%.1f", v.X(c[1].x)) +
         "\" y1=\"" + F("%.1f", v.Y(c[1].y)) + "\" x2=\"" + F("%.1f", v.X(c[3].x)) +
         "\" y2=\"" + F("%.1f", v.Y(c[3].y)) + "\" stroke=\"#000\" stroke-width=\"1.5\"/>\n";
  }
  if (labels && !car.is_obstacle()) {
    s += "<text x=\"" + F("%.1f", v.X(car.position.x)) + "\" y=\"" +
         F("%.1f", v.Y(car.position.y) - car.width * v.scale) +
         "\" font-size=\"10\" text-anchor=\"middle\" fill=\"#333\">" +
         (is_ego ? std::string("ego") : std::to_string(car.label)) + "</text>\n";
  }
  return s;
}

std::string Frame(const World& w, const View& v, const RenderOptions& o) {
  std::string s = "<rect width=\"" + F("%.1f", v.W()) + "\" height=\"" + F("%.1f", v.H()) +
                  "\" fill=\"#6a9a5a\"/>\n";
  s += Lanes(w, v);
  for (const Vehicle& obj : w.road().objects()) s += Car(obj, v, false, o.labels);
  for (int i = 0; i < static_cast<int>(w.road().vehicles().size()); ++i) {
    s += Car(w.road().vehicle(i), v, i == w.ego_index(), o.labels);
  }
  if (o.labels) {
    const Vehicle& e = w.ego();
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s  step %d  speed %.1f m/s%s",
                  std::string(TaskName(w.task())).c_str(), w.episode_step(), e.speed,
                  e.crashed ? "  CRASHED" : "");
    s += std::string("<text x=\"6\" y=\"14\" font-size=\"12\" font-family=\"sans-serif\" "
                     "fill=\"#fff\">") + buf + "</text>\n";
  }
  return s;
}

std::string Svg(double w, double h, const std::string& body) {
  return "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + F("%.0f", w) + "\" height=\"" +
         F("%.0f", h) + "\" viewBox=\"0 0 " + F("%.1f", w) + " " + F("%.1f", h) + "\">\n" + body +
         "</svg>\n";
}

std::string Polygon(const std::array<Vec2, 4>& c, const View& v, const char* fill, double stroke) {
  std::string pts;
  for (const Vec2& p : c) pts += F("%.1f", v.X(p.x)) + "," + F("%.1f", v.Y(p.y)) + " ";
  return "<polygon points=\"" + pts + "\" fill=\"" + fill + "\" stroke=\"#222\" stroke-width=\"" +
         F("%.1f", stroke) + "\"/>\n";
}

// Observation layout (sim/observation.cc): ego row, 10 vehicle rows, obstacle, lane flags.
constexpr int kRow = 7, kVehicles = 10;
constexpr int kObstacle = kRow * (1 + kVehicles), kLaneFlags = kObstacle + 3;

}  // namespace

std::string RenderObservationSvg(std::span<const double> obs, const RenderOptions& options) {
  if (obs.size() != FeatureSchema().size()) std::abort();  // programmer error: wrong layout
  const double half = options.view_length / 4;
  const View v{-half, -20, half, 20, options.scale};
  std::string s = "<rect width=\"" + F("%.1f", v.W()) + "\" height=\"" + F("%.1f", v.H()) +
                  "\" fill=\"#6a9a5a\"/>\n";
  const double lane_w = 4.0;
  const double ego_y = 0.0;
  for (int side = -1; side <= 1; ++side) {
    if (side == -1 && obs[kLaneFlags] < 0.5) continue;
    if (side == 1 && obs[kLaneFlags + 1] < 0.5) continue;
    const double y = ego_y + side * lane_w;
    s += "<rect x=\"0\" y=\"" + F("%.1f", v.Y(y - lane_w / 2)) + "\" width=\"" + F("%.1f", v.W()) +
         "\" height=\"" + F("%.1f", lane_w * v.scale) +
         "\" fill=\"#d8d8d8\" stroke=\"#fff\" stroke-dasharray=\"6,6\"/>\n";
  }
  const double ego_heading = std::atan2(obs[6], obs[5]);
  s += Polygon(RectangleCorners({0, 0}, 5.0, 2.0, ego_heading), v, "#2f7de1", 2);
  for (int i = 0; i < kVehicles; ++i) {
    const double* r = obs.data() + kRow * (1 + i);
    if (r[0] < 0.5) continue;
    s += Polygon(RectangleCorners({r[1], r[2]}, 5.0, 2.0, std::atan2(r[6], r[5])), v, "#f0b030",
                 0.8);
    if (options.labels) {
      char buf[48];
      std::snprintf(buf, sizeof buf, "%d: %+.1f m/s", i, r[3]);
      s += "<text x=\"" + F("%.1f", v.X(r[1])) + "\" y=\"" + F("%.1f", v.Y(r[2]) - 2 * v.scale) +
           "\" font-size=\"9\" text-anchor=\"middle\" fill=\"#222\">" + buf + "</text>\n";
    }
  }
  if (obs[kObstacle] > 0.5) {
    s += Polygon(RectangleCorners({obs[kObstacle + 1], obs[kObstacle + 2]}, 2.0, 2.0, 0.0), v,
                 "#777777", 0.8);
  }
  if (options.labels) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "observation: ego %.1f m/s (vehicles: relative speed)",
                  std::hypot(obs[3], obs[4]));
    s += "<text x=\"6\" y=\"" + F("%.1f", v.H() - 6) +
         "\" font-size=\"12\" font-family=\"sans-serif\" fill=\"#fff\">" + buf + "</text>\n";
  }
  return Svg(v.W(), v.H(), s);
}

std::string RenderSvg(const World& world, const RenderOptions& options) {
  const View v = MakeView(world, options);
  return Svg(v.W(), v.H(), Frame(world, v, options));
}

std::string RenderEpisodeSvg(std::span<const World> frames, const RenderOptions& options) {
  std::string body;
  double y = 0, width = 0;
  for (const World& w : frames) {
    const View v = MakeView(w, options);
    body += "<g transform=\"translate(0," + F("%.1f", y) + ")\">\n" + Frame(w, v, options) +
            "</g>\n";
    y += v.H() + 4;
    width = std::max(width, v.W());
  }
  return Svg(width, std::max(y - 4, 1.0), body);
}

}  // namespace rbs::sim
