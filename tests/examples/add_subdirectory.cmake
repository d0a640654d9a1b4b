# A parent project that adds this repository with add_subdirectory and nothing else (no
# find_package(Torch) of its own) configures and generates: the failure this guards against was
# "Error evaluating generator expression ... Target torch_cpu not found" at generate time.
# Configure and generate only: building would recompile the libraries.
#   cmake -DSOURCE=<repo> -DWORK=<scratch dir> -P add_subdirectory.cmake
file(REMOVE_RECURSE ${WORK})
# Twice: a parent that finds nothing itself, and one that calls find_package(Torch) first (the
# usual LibTorch project), whose targets this repository must then leave alone.
foreach(parent_finds_torch OFF ON)
  set(dir ${WORK}/${parent_finds_torch})
  set(pre "")
  if(parent_finds_torch)
    set(pre "find_package(Torch REQUIRED)\n")
  endif()
  file(WRITE ${dir}/src/CMakeLists.txt "cmake_minimum_required(VERSION 3.18)
project(parent LANGUAGES CXX)
${pre}add_subdirectory(${SOURCE} adaptive_rollout)
add_executable(user main.cpp)
target_link_libraries(user PRIVATE ar::agents)
")
  file(WRITE ${dir}/src/main.cpp "#include \"agents/adaptive_rollout.h\"\nint main() { return 0; }\n")
  execute_process(COMMAND ${CMAKE_COMMAND} -S ${dir}/src -B ${dir}/build -DCMAKE_BUILD_TYPE=Release
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "add_subdirectory of the repository (parent finds Torch: ${parent_finds_torch}) failed to "
                        "configure (exit ${rc}):\n${out}\n${err}")
  endif()
endforeach()
