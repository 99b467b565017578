# A project outside rbs that uses the installed package: both embedding examples, built against
# find_package(rbs) only (tests/install_test.sh).
cmake_minimum_required(VERSION 3.25)
project(rbs_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(rbs CONFIG REQUIRED)
set(RBS_EXAMPLES "" CACHE PATH "rbs's examples/embed")

add_executable(embed_shield ${RBS_EXAMPLES}/embed_shield.cc)
target_link_libraries(embed_shield PRIVATE rbs::rulebase rbs::solver)
add_executable(train_ppo_rs ${RBS_EXAMPLES}/train_ppo_rs.cc)
target_link_libraries(train_ppo_rs PRIVATE rbs::loop)
