# Shared build helpers for adaptive-rollout targets.

# Warnings every target gets.
function(ar_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(AR_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# Torch headers cost ~15 s per translation unit on 2 cores. One precompiled header holding
# torch/torch.h is built once (target ar_torch_pch) and reused by every target that includes torch.
# REUSE_FROM needs identical compile flags, so every torch target goes through this function.
function(ar_use_torch_pch target)
  if(AR_USE_PCH)
    if(NOT TARGET ar_torch_pch)
      message(FATAL_ERROR "ar_torch_pch must be defined before ${target}")
    endif()
    target_precompile_headers(${target} REUSE_FROM ar_torch_pch)
  endif()
endfunction()

# Adds a GoogleTest executable `name` from the given sources, linked to the listed libraries,
# with every TEST registered in ctest. Usage: ar_add_test(name SOURCES a.cpp b.cpp LIBS ar::envs)
# With AR_TEST_PER_CASE OFF the executable is registered as two gtest shards (name.shard0/1)
# instead: a process per TEST costs ~2.6 s of start-up and leak check under the sanitizers,
# which was 85% of the sanitizer ctest time (199 processes).
function(ar_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  # tests/test_main.cpp: one torch/OpenBLAS thread per test process, like the mains.
  target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/test_main.cpp)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} ar::framework GTest::gtest GTest::gmock)
  ar_set_warnings(${name})
  ar_use_torch_pch(${name})
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  if(AR_TEST_PER_CASE)
    gtest_discover_tests(${name}
      DISCOVERY_TIMEOUT 60
      PROPERTIES LABELS "${ARG_LABELS}")
  else()
    foreach(shard 0 1)
      add_test(NAME ${name}.shard${shard} COMMAND ${name})
      set_tests_properties(${name}.shard${shard} PROPERTIES LABELS "${ARG_LABELS}"
        ENVIRONMENT "GTEST_TOTAL_SHARDS=2;GTEST_SHARD_INDEX=${shard}")
    endforeach()
  endif()
endfunction()

# A main (experiment, benchmark or example) linked to the whole library and CLI11.
function(ar_add_main name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ar::agents ar::framework CLI11::CLI11)
  ar_set_warnings(${name})
  ar_use_torch_pch(${name})
endfunction()
