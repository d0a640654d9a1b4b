cmake_minimum_required(VERSION 3.18)
project(adaptive_rollout VERSION 0.1.0 LANGUAGES CXX)

# Tests and experiment mains only when this is the top-level project (fmt / google-benchmark style).
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(AR_MASTER_PROJECT ON)
else()
  set(AR_MASTER_PROJECT OFF)
endif()
option(AR_BUILD_TESTS "Build the GoogleTest suites" ${AR_MASTER_PROJECT})
option(AR_BUILD_EXPERIMENTS "Build the experiment mains" ${AR_MASTER_PROJECT})
option(AR_WERROR "Treat compiler warnings as errors" OFF)
option(AR_INSTALL "Add the install rules (headers, libraries, package, mains)" ${AR_MASTER_PROJECT})
option(AR_USE_PCH "Precompile torch/torch.h once and reuse it in every torch target" ON)
option(AR_TEST_PER_CASE "Register every TEST as its own ctest test (OFF: each test executable runs as a few gtest shards)" ON)
option(AR_SLOW_TESTS "Build the learning checks (tests labelled slow)" ON)
# e.g. -DAR_SANITIZE=address,undefined (scripts/test.sh builds build-asan so for the unit tests).
set(AR_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list for every target (empty: none)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(AR_SANITIZE)
  # For every target alike (the precompiled header must see the same flags as its users). UBSan
  # findings abort instead of printing and going on, so a test with one fails.
  add_compile_options(-fsanitize=${AR_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${AR_SANITIZE})
endif()

set(AR_DEPENDENCY_TARGETS torch torch_cpu torch_library c10 Eigen3::Eigen spdlog::spdlog CLI11::CLI11)
set(AR_NEW_DEPENDENCY_TARGETS "")
foreach(dep ${AR_DEPENDENCY_TARGETS})
  if(NOT TARGET ${dep})
    list(APPEND AR_NEW_DEPENDENCY_TARGETS ${dep})
  endif()
endforeach()
find_package(Torch REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
include(GNUInstallDirs)

# Under add_subdirectory the dependencies' imported targets would be visible in this folder
# only, and the parent's targets that link ar::* could not resolve torch's own (torch_cpu):
# make global those that our find_package calls created (a parent that found them first owns
# them, and they are visible to it already).
if(NOT AR_MASTER_PROJECT)
  foreach(dep ${AR_NEW_DEPENDENCY_TARGETS})
    if(TARGET ${dep})
      get_target_property(imported ${dep} IMPORTED)
      get_target_property(aliased ${dep} ALIASED_TARGET)
      if(imported AND NOT aliased)
        set_target_properties(${dep} PROPERTIES IMPORTED_GLOBAL TRUE)
      endif()
    endif()
  endforeach()
endif()

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(ArHelpers)

# Every ar target links ar_deps, so all of them compile with identical flags and can share the
# precompiled header below.
add_library(ar_deps INTERFACE)
target_link_libraries(ar_deps INTERFACE torch Eigen3::Eigen spdlog::spdlog)
set_target_properties(ar_deps PROPERTIES EXPORT_NAME deps)


if(AR_USE_PCH)
  add_library(ar_torch_pch OBJECT cmake/pch.cpp)
  target_link_libraries(ar_torch_pch PRIVATE ar_deps)
  # Same warning flags as every consumer: -Wpedantic changes predefined macros, and gcc refuses
  # a PCH built with different ones (-Winvalid-pch).
  ar_set_warnings(ar_torch_pch)
  target_precompile_headers(ar_torch_pch PRIVATE <torch/torch.h> <Eigen/Core> <spdlog/spdlog.h>)
endif()

# Dependencies point one way: envs, models -> framework -> agents -> experiments.
add_subdirectory(envs)
add_subdirectory(models)
add_subdirectory(framework)
add_subdirectory(agents)

if(AR_BUILD_EXPERIMENTS)
  add_subdirectory(experiments)
  add_subdirectory(examples)
endif()

# The package: `cmake --install build --prefix P` installs the libraries, their headers under
# P/include/adaptive_rollout, the mains and their gnuplot scripts, and
# P/lib/cmake/adaptive_rollout, so that find_package(adaptive_rollout CONFIG REQUIRED) gives
# ar::envs_core, ar::envs, ar::models, ar::framework, ar::agents (and ar::compare_agents).
if(AR_INSTALL)
include(CMakePackageConfigHelpers)
set(AR_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/adaptive_rollout)
install(TARGETS ar_deps ar_envs_core ar_envs ar_models ar_framework ar_agents EXPORT adaptive_rolloutTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
foreach(dir envs models framework agents)
  install(DIRECTORY ${dir}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/adaptive_rollout/${dir} FILES_MATCHING PATTERN "*.h")
endforeach()
install(EXPORT adaptive_rolloutTargets NAMESPACE ar:: DESTINATION ${AR_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/adaptive_rolloutConfig.cmake.in ${PROJECT_BINARY_DIR}/adaptive_rolloutConfig.cmake
                              INSTALL_DESTINATION ${AR_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/adaptive_rolloutConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/adaptive_rolloutConfig.cmake ${PROJECT_BINARY_DIR}/adaptive_rolloutConfigVersion.cmake
        DESTINATION ${AR_INSTALL_CMAKEDIR})
endif()

if(AR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
