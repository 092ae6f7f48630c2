find_package(benchmark REQUIRED)
# Per-frame cost of the core, Google Benchmark. Figures go to docs/performance.md.
add_executable(cep_bench
  bench_main.cpp
  feature_extractor_bench.cpp
  detector_bench.cpp
  svm_bench.cpp
  pipeline_bench.cpp
  ${PROJECT_SOURCE_DIR}/tests/support/test_data.cpp
  ${PROJECT_SOURCE_DIR}/tests/support/test_model.cpp
)
target_include_directories(cep_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(cep_bench PRIVATE cep::core benchmark::benchmark LibSvm::svm cep::build_flags)
add_subdirectory(load)
