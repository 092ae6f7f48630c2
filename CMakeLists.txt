cmake_minimum_required(VERSION 3.25)
project(cep VERSION 0.1.0 LANGUAGES CXX)

# CEP — Contact Event Pipeline. See README.md for the two set-up commands.

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(CEP_WERROR "Treat compiler warnings as errors" OFF)
set(CEP_SANITIZE "" CACHE STRING "Sanitizer build: empty, 'address' (ASan+UBSan) or 'thread' (TSan)")
set_property(CACHE CEP_SANITIZE PROPERTY STRINGS "" address thread)
# The binaries are built from source on the machine that runs them (README), so
# the per-frame kernels may use that CPU's vector units. Turn off to build
# binaries that run on any x86-64.
option(CEP_NATIVE "Optimise for the building machine's CPU (-march=native)" ON)
option(CEP_BUILD_TESTS "Build the test suite" ON)
option(CEP_BUILD_BENCH "Build the benchmarks" ON)

# Warnings and sanitizers apply to every CEP target through this interface target.
add_library(cep_build_flags INTERFACE)
add_library(cep::build_flags ALIAS cep_build_flags)
target_compile_options(cep_build_flags INTERFACE -Wall -Wextra -Wshadow -Wnon-virtual-dtor -Wpedantic)
if(CEP_WERROR)
  target_compile_options(cep_build_flags INTERFACE -Werror)
endif()
# GCC 12 reports false -Wrestrict positives inside libstdc++ for `"literal" + std::string`
# at -O2 and above (GCC bug 105651, fixed in GCC 13).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(cep_build_flags INTERFACE -Wno-restrict)
endif()
if(CEP_NATIVE)
  target_compile_options(cep_build_flags INTERFACE -march=native)
endif()
# Sanitizer instrumentation changes GCC 12's inlining so that it reports false (maybe-)
# uninitialised uses inside system headers (its AVX-512 intrinsics, std::function in
# std::regex); the plain -Werror build keeps those warnings, sanitizer builds drop them.
if(CEP_SANITIZE STREQUAL "address")
  target_compile_options(cep_build_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                                                   -Wno-maybe-uninitialized -Wno-uninitialized)
  target_link_options(cep_build_flags INTERFACE -fsanitize=address,undefined)
elseif(CEP_SANITIZE STREQUAL "thread")
  target_compile_options(cep_build_flags INTERFACE -fsanitize=thread -fno-omit-frame-pointer -Wno-maybe-uninitialized -Wno-uninitialized)
  target_link_options(cep_build_flags INTERFACE -fsanitize=thread)
elseif(NOT CEP_SANITIZE STREQUAL "")
  message(FATAL_ERROR "CEP_SANITIZE must be empty, 'address' or 'thread', not '${CEP_SANITIZE}'")
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CLI11 REQUIRED)
find_package(LibSvm REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(mujoco 2.2 REQUIRED)
find_package(SQLite3 3.31 REQUIRED)
find_package(Threads REQUIRED)
find_package(Protobuf 3.21 REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(spdlog 1.10 REQUIRED)

add_subdirectory(core)
add_subdirectory(analysis)
add_subdirectory(io)
add_subdirectory(proto)
add_subdirectory(registry)
add_subdirectory(trainer)
add_subdirectory(server)
add_subdirectory(sim)
add_subdirectory(client)

if(CEP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CEP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
