// Road networks of the scenarios, built as highway-env v1.5 builds them (node names, lane
// order, geometry): straight_road_network, merge_env, intersection_env, two_way_env, u_turn_env.
#include <cmath>

#include "sim/world.h"

namespace rbs::sim {
namespace {

constexpr double kW = Lane::kDefaultWidth;

std::shared_ptr<const RoadNetwork> Straight(int lanes, double speed_limit) {
  auto net = std::make_shared<RoadNetwork>();
  for (int i = 0; i < lanes; ++i) {
    net->AddLane("0", "1",
                 Lane::Straight({0.0, i * kW}, {10000.0, i * kW}, kW, false, speed_limit));
  }
  return net;
}

std::shared_ptr<const RoadNetwork> Merge() {
  auto net = std::make_shared<RoadNetwork>();
  const double ends[4] = {150, 80, 80, 150};
  const double y[2] = {0, kW};
  for (int i = 0; i < 2; ++i) {
    net->AddLane("a", "b", Lane::Straight({0, y[i]}, {ends[0] + ends[1], y[i]}));
    net->AddLane("b", "c", Lane::Straight({ends[0] + ends[1], y[i]},
                                          {ends[0] + ends[1] + ends[2], y[i]}));
    net->AddLane("c", "d", Lane::Straight({ends[0] + ends[1] + ends[2], y[i]},
                                          {ends[0] + ends[1] + ends[2] + ends[3], y[i]}));
  }
  const double amplitude = 3.25;
  const Lane ljk = Lane::Straight({0, 6.5 + 4 + 4}, {ends[0], 6.5 + 4 + 4}, kW, true);
  const Lane lkb = Lane::Sine(ljk.Position(ends[0], -amplitude),
                              ljk.Position(ends[0] + ends[1], -amplitude), amplitude,
                              2 * kPi / (2 * ends[1]), kPi / 2, kW, true);
  const Vec2 p = lkb.Position(ends[1], 0);
  const Lane lbc = Lane::Straight(p, p + Vec2{ends[2], 0}, kW, true);
  net->AddLane("j", "k", ljk);
  net->AddLane("k", "b", lkb);
  net->AddLane("b", "c", lbc);
  return net;
}

Vec2 Rotate(double angle, Vec2 v) {
  const double c = std::cos(angle), s = std::sin(angle);
  return {c * v.x - s * v.y, s * v.x + c * v.y};
}

std::shared_ptr<const RoadNetwork> Intersection() {
  auto net = std::make_shared<RoadNetwork>();
  const double lane_width = kW;
  const double right_turn_radius = lane_width + 5;
  const double left_turn_radius = right_turn_radius + lane_width;
  const double outer_distance = right_turn_radius + lane_width / 2;
  const double access_length = 50 + 50;
  auto deg = [](double d) { return d * (kPi / 180.0); };
  for (int corner = 0; corner < 4; ++corner) {
    const double angle = deg(90.0 * corner);
    const bool horizontal = corner % 2 == 1;
    const int priority = horizontal ? 3 : 1;
    const std::string k = std::to_string(corner);
    const std::string prev = std::to_string((corner + 3) % 4);
    const std::string next = std::to_string((corner + 1) % 4);
    const std::string opp = std::to_string((corner + 2) % 4);
    Vec2 start = Rotate(angle, {lane_width / 2, access_length + outer_distance});
    Vec2 end = Rotate(angle, {lane_width / 2, outer_distance});
    net->AddLane("o" + k, "ir" + k, Lane::Straight(start, end, kW, false, 10, priority));
    const Vec2 r_center = Rotate(angle, {outer_distance, outer_distance});
    net->AddLane("ir" + k, "il" + prev,
                 Lane::Circular(r_center, right_turn_radius, angle + deg(180), angle + deg(270),
                                true, kW, false, 10, priority));
    const Vec2 l_center = Rotate(
        angle, {-left_turn_radius + lane_width / 2, left_turn_radius - lane_width / 2});
    net->AddLane("ir" + k, "il" + next,
                 Lane::Circular(l_center, left_turn_radius, angle + deg(0), angle + deg(-90),
                                false, kW, false, 10, priority - 1));
    start = Rotate(angle, {lane_width / 2, outer_distance});
    end = Rotate(angle, {lane_width / 2, -outer_distance});
    net->AddLane("ir" + k, "il" + opp, Lane::Straight(start, end, kW, false, 10, priority));
    start = Rotate(angle, {access_length + outer_distance, lane_width / 2});
    end = Rotate(angle, {outer_distance, lane_width / 2});
    net->AddLane("il" + prev, "o" + prev, Lane::Straight(end, start, kW, false, 10, priority));
  }
  return net;
}

std::shared_ptr<const RoadNetwork> TwoWay() {
  auto net = std::make_shared<RoadNetwork>();
  const double length = 800;
  net->AddLane("a", "b", Lane::Straight({0, 0}, {length, 0}));
  net->AddLane("a", "b", Lane::Straight({0, kW}, {length, kW}));
  net->AddLane("b", "a", Lane::Straight({length, 0}, {0, 0}));
  return net;
}

std::shared_ptr<const RoadNetwork> UTurn() {
  auto net = std::make_shared<RoadNetwork>();
  const double length = 128;
  net->AddLane("c", "d", Lane::Straight({length, kW}, {0, kW}));
  net->AddLane("c", "d", Lane::Straight({length, 0}, {0, 0}));
  const Vec2 center{length, kW + 20};
  const double radius = 20;
  const double radii[2] = {radius, radius + kW};
  for (int lane = 0; lane < 2; ++lane) {
    net->AddLane("b", "c", Lane::Circular(center, radii[lane], 90 * (kPi / 180.0),
                                          -90 * (kPi / 180.0), false));
  }
  const double offset = 2 * radius;
  net->AddLane("a", "b", Lane::Straight({0, (2 * kW + offset) - kW}, {length, (2 * kW + offset) - kW}));
  net->AddLane("a", "b", Lane::Straight({0, 2 * kW + offset}, {length, 2 * kW + offset}));
  return net;
}

}  // namespace

std::shared_ptr<const RoadNetwork> MakeNetwork(std::string_view scenario, int lanes) {
  if (scenario == "straight" || scenario == "highway") return Straight(lanes, 30.0);
  if (scenario == "merge" || scenario == "ego_merge") return Merge();
  if (scenario == "intersection") return Intersection();
  if (scenario == "two_way") return TwoWay();
  if (scenario == "u_turn") return UTurn();
  return nullptr;
}

IdmParams ScenarioIdm(std::string_view scenario) {
  IdmParams p;
  if (scenario == "intersection") {
    p.distance_wanted = 7.0;
    p.comfort_acc_max = 6.0;
    p.comfort_acc_min = -3.0;
  }
  return p;
}

}  // namespace rbs::sim
