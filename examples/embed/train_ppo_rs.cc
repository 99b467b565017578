// PPO-RS on multi_task with the expert library as the mistake analyst: the paper's loop from
// another C++ program, through the loop library (loop/training_session.h is its manual).
// Usage: train_ppo_rs [STEPS [OUT_DIR [DATA_DIR]]]   (DATA_DIR: an installed share/rbs)
#include <cstdio>
#include <exception>
#include <string>

#include "loop/data.h"
#include "loop/training_session.h"

int main(int argc, char** argv) {
  rbs::loop::TrainOptions o;
  o.algo = "ppo-rs";                          // PPO with the rule shield
  o.env = "multi_task";                       // the paper's six-task mix
  o.steps = argc > 1 ? std::stoll(argv[1]) : 100000;
  o.seed = 1;
  o.mae = "library";                          // crashes -> library rules -> Z3 -> the shield
  o.library_file = rbs::loop::FindDataFile("rules/highway.rules", argc > 3 ? argv[3] : "");
  o.out = argc > 2 ? argv[2] : "runs/embedded";
  o.on_progress = [](const rbs::loop::TrainProgress& p) {
    if (p.last) std::printf("%lld steps, %lld episodes\n", (long long)p.steps,
                            (long long)p.episodes);
  };
  try {
    const rbs::loop::TrainSummary s = rbs::loop::RunTraining(o);
    std::printf("crash rate %.3f in the first fifth, %.3f in the last; %d rules accepted from %d "
                "incidents; files in %s\n", s.first_fifth_crash_rate, s.last_fifth_crash_rate,
                s.rules_accepted, s.incidents, s.out_dir.c_str());
  } catch (const std::exception& e) {  // rbs::loop::InputError: a bad option or file
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  return 0;
}
