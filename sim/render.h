#pragma once
// Top-down SVG pictures of a world: lanes (with their edges), vehicles as rotated 5 x 2 m
// rectangles with a heading tick, the ego highlighted, crashed vehicles marked (red, with a
// cross), obstacles in grey. Pure functions returning the SVG text.
#include <span>
#include <string>

#include "sim/world.h"

namespace rbs::sim {

struct RenderOptions {
  double view_length = 200.0;  // m of road shown around the ego (x and y), > 0
  double scale = 4.0;          // pixels per metre, > 0
  bool labels = true;          // vehicle labels and a caption (task, step, speed)
};

// One state.
std::string RenderSvg(const World& world, const RenderOptions& options = {});
// An episode: the frames stacked vertically (a strip), each with its caption.
std::string RenderEpisodeSvg(std::span<const World> frames, const RenderOptions& options = {});

// A state as the agent sees it: an observation in the layout of FeatureSchema() (88 values),
// drawn around the ego with the other vehicles and the obstacle at their relative positions.
// The ego's lane and the neighbouring lanes the lane flags report are drawn as straight bands
// along the world x axis (the observation has no road geometry). Used for witness states and
// incidents in the rule-base audit. Precondition: observation.size() == FeatureSchema().size().
std::string RenderObservationSvg(std::span<const double> observation,
                                 const RenderOptions& options = {});

}  // namespace rbs::sim
