#pragma once
// The observation layout and its feature schema (sim.md "Observation"; the contract file
// examples/schemas/highway.json). 88 doubles, SI units, unnormalized:
//   [0, 7)    ego: present, x, y, vx, vy, cos_h, sin_h (absolute, world frame)
//   [7, 77)   10 vehicle rows, same features, x, y, vx, vy relative to the ego in world axes,
//             cos_h, sin_h absolute; the vehicles within 200 m (Euclidean), sorted (stably) by
//             |longitudinal distance along the ego's lane|, vehicles behind included, rows of
//             zeros after the last vehicle
//   [77, 80)  nearest road obstacle within 200 m: present, x, y relative to the ego
//   80, 81    lane_left_exists, lane_right_exists (lane id - 1 / id + 1 on the ego's road)
//   [82, 88)  one-hot task: highway, merge, ego_merge, intersection, two_way, u_turn
#include <span>
#include <string>
#include <vector>

namespace rbs::sim {

class Road;
struct Vehicle;

struct Feature {
  std::string name;   // "ego.vx", "vehicles.3.x", "obstacles.0.present", "task_merge", ...
  std::string group;  // "ego", "vehicles", "obstacles", "lane", "task"
  bool is_bool = false;
  double lo = 0.0;    // declared range (the observation stays inside it)
  double hi = 0.0;
  std::string unit;   // "m", "m/s" or ""
  std::string doc;
};

// The 88 features in observation order (identical to examples/schemas/highway.json).
const std::vector<Feature>& FeatureSchema();

// A fact every observation WriteObservation writes satisfies (a domain invariant of the schema;
// the kinds are those of rulebase/schema.h, InvariantKind). Plain data: sim knows no rule types.
struct ObservationInvariant {
  std::string kind;                   // "always", "unit", "disc", "absent_zero", "present_first",
                                      // "one_hot", "forward"
  std::string row;                    // "ego", "vehicles", "obstacles" (row kinds)
  std::vector<std::string> fields;    // "unit", "disc": the two fields
  std::vector<std::string> features;  // "always": one flat name; "one_hot": the names
  double tolerance = 0.0;             // "unit": |cos^2 + sin^2 - 1| <= tolerance
  double radius = 0.0;                // "disc": x^2 + y^2 <= radius^2
};

// The invariants of the highway observation:
//   ego.present is 1; the ego never moves backwards (its velocity along its heading is >= 0);
//   the ego's and every present vehicle's (cos_h, sin_h) is a unit vector
//   (within 1e-6, which covers float32 storage); present vehicles and the obstacle lie within
//   the 200 m perception disc; absent vehicle and obstacle slots are all 0; present vehicle
//   slots come first; exactly one task flag is 1.
const std::vector<ObservationInvariant>& ObservationInvariants();
// The schema as JSON in the format of examples/schemas/highway.json.
std::string FeatureSchemaJson();

// Writes the observation of vehicle `ego` on `road` for task index `task` (0..5).
void WriteObservation(const Road& road, int ego, int task, std::span<double> out);

}  // namespace rbs::sim
