# `cmake --install BUILD --prefix P`: P/bin/rbs, the static libraries, the public headers,
# P/share/rbs (the expert library, the schema, example configs) and the CMake package
# (P/lib/cmake/rbs: find_package(rbs CONFIG REQUIRED) gives rbs::loop, rbs::solver, ...).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(RBS_DATA_DIR ${CMAKE_INSTALL_DATADIR}/rbs)
set(rbs_modules json sim rulebase solver rl audit loop)
foreach(m IN LISTS rbs_modules)
  # The modules say PUBLIC ${PROJECT_SOURCE_DIR}; installed, the headers are in P/include.
  set_target_properties(rbs_${m} PROPERTIES EXPORT_NAME ${m}
    INTERFACE_INCLUDE_DIRECTORIES
      "$<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>;$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
  add_library(rbs::${m} ALIAS rbs_${m})
  install(DIRECTORY ${m} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
endforeach()
list(TRANSFORM rbs_modules PREPEND rbs_ OUTPUT_VARIABLE rbs_targets)
install(TARGETS ${rbs_targets} EXPORT rbsTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS rbs RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY examples/rules examples/schemas examples/configs DESTINATION ${RBS_DATA_DIR})

install(EXPORT rbsTargets NAMESPACE rbs:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rbs)
configure_package_config_file(cmake/rbsConfig.cmake.in
  ${PROJECT_BINARY_DIR}/rbsConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rbs
  PATH_VARS RBS_DATA_DIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/rbsConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/rbsConfig.cmake ${PROJECT_BINARY_DIR}/rbsConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rbs)
