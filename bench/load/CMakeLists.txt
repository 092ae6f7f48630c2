# The load benchmark of the classifier server (docs/performance.md, "Load generator"):
# cep-load drives K robot streams against a cep.v1.Monitor server; cep-echo-server is the bare
# gRPC anchor with the same threading model and message sizes but no pipeline.

# Pure parts (schedule, percentiles, replay layout), unit-tested by cep_bench_load_tests.
add_library(cep_load_support STATIC
  pacing.cpp
  latency_stats.cpp
  replay_source.cpp
)
target_include_directories(cep_load_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_load_support PUBLIC cep::core PRIVATE cep::build_flags)

add_executable(cep-load
  load_main.cpp
  load_run.cpp
)
target_link_libraries(cep-load PRIVATE cep_load_support cep::io cep::core cep::proto CLI11::CLI11
  nlohmann_json::nlohmann_json Threads::Threads cep::build_flags)
# The bundled recordings, the default of --recordings.
target_compile_definitions(cep-load PRIVATE CEP_SAMPLES_DIR="${PROJECT_SOURCE_DIR}/data/samples")

add_executable(cep-echo-server echo_server.cpp)
target_link_libraries(cep-echo-server PRIVATE cep::proto CLI11::CLI11 Threads::Threads cep::build_flags)
