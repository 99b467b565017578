#pragma once
// Helpers shared by the loop tests (tests_loop).
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>
#include <string>

#include "sim/scene.h"

namespace rbs::test {

// A committed scene of examples/scenes/, parsed; fails the test when it does not parse.
inline sim::Scene LoadScene(const std::string& name) {
  std::ifstream in(std::string(RBS_SOURCE_DIR) + "/examples/scenes/" + name);
  std::stringstream text;
  text << in.rdbuf();
  sim::Scene scene;
  std::string error;
  if (!sim::ParseScene(text.str(), &scene, &error)) FAIL("scene " << name << ": " << error);
  return scene;
}

}  // namespace rbs::test
