#pragma once
// Config keys from JSON values, for the scene reader (internal to sim/: the JSON library stays
// out of sim's public headers).
#include <string>
#include <string_view>

#include "json/json.h"
#include "sim/config.h"

namespace rbs::sim {

// SetConfigText for a value already read as JSON (a scene file's "config" object).
std::string SetConfigKey(Config* config, std::string_view key, const json::Json& value);

}  // namespace rbs::sim
