#include "cli/observation_picture.h"

#include "loop/sim_env.h"
#include "sim/render.h"

namespace rbs::cli {

using loop::HighwaySchema;

audit::SvgRenderer ObservationPicture(const rulebase::Schema& schema) {
  if (schema.Digest() != HighwaySchema().Digest()) return nullptr;
  return [](std::span<const double> observation) {
    sim::RenderOptions options;
    options.view_length = 160.0;  // 80 m around the ego
    options.scale = 6.0;
    return sim::RenderObservationSvg(observation, options);
  };
}

}  // namespace rbs::cli
