# The Python module `rbs`: the extension rbs._rbs (pybind11) and the pure-Python package
# around it, assembled in ${CMAKE_BINARY_DIR}/python/rbs so that
#   PYTHONPATH=build/python /usr/bin/python3 -c "import rbs"
# works from the build tree; `cmake --install` puts the package into the prefix's
# site-packages (RBS_PYTHON_INSTALL_DIR, e.g. lib/python3/dist-packages on Debian).
set(rbs_python_dir ${CMAKE_BINARY_DIR}/python/rbs)
pybind11_add_module(rbs_python MODULE
  env.cc
  incidents.cc
  live_base.cc
  masking.cc
  module.cc
  rule_base.cc
  shield.cc
  train.cc
  vector_env.cc
)
set_target_properties(rbs_python PROPERTIES
  OUTPUT_NAME _rbs
  LIBRARY_OUTPUT_DIRECTORY ${rbs_python_dir})
target_include_directories(rbs_python PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_python PRIVATE rbs_loop)

set(rbs_python_sources __init__.py _errors.py _train.py gym.py _rbs.pyi py.typed)
set(rbs_python_copies)
foreach(f IN LISTS rbs_python_sources)
  add_custom_command(OUTPUT ${rbs_python_dir}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/rbs/${f} ${rbs_python_dir}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rbs/${f})
  list(APPEND rbs_python_copies ${rbs_python_dir}/${f})
endforeach()
add_custom_target(rbs_python_package ALL DEPENDS ${rbs_python_copies})
add_dependencies(rbs_python rbs_python_package)

# site-packages relative to the install prefix, as the interpreter reports it for that prefix.
if(NOT DEFINED RBS_PYTHON_INSTALL_DIR)
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c
      "import sysconfig; print(sysconfig.get_path('purelib', 'posix_prefix', vars={'base': '', 'platbase': ''}).lstrip('/'))"
    OUTPUT_VARIABLE rbs_purelib OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(RBS_PYTHON_INSTALL_DIR "${rbs_purelib}" CACHE STRING
      "Where cmake --install puts the Python package rbs, relative to the prefix")
endif()
install(TARGETS rbs_python LIBRARY DESTINATION ${RBS_PYTHON_INSTALL_DIR}/rbs)
install(FILES ${rbs_python_copies} DESTINATION ${RBS_PYTHON_INSTALL_DIR}/rbs)

# The pytest suites (python/tests/), one ctest each so that ctest -j runs them side by side,
# with the interpreter the module was built for and the build tree's package.
if(RBS_BUILD_TESTS)
  foreach(suite env shield rule_base examples train incidents live vector_env)
    add_test(NAME python_${suite}
      COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
              ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_${suite}.py)
    set_tests_properties(python_${suite} PROPERTIES TIMEOUT 300
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;RBS_BIN=$<TARGET_FILE:rbs>;RBS_SOURCE_DIR=${PROJECT_SOURCE_DIR};PYTHONDONTWRITEBYTECODE=1")
  endforeach()
endif()
