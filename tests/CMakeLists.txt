find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests of cep::core, one file per source file.
add_executable(cep_core_tests
  support/alloc_counter.cpp
  support/test_data.cpp
  support/test_model.cpp
  core/frame_test.cpp
  core/frame_layout_test.cpp
  core/recording_csv_test.cpp
  core/name_rule_test.cpp
  core/json_unique_test.cpp
  core/feature_extractor_test.cpp
  core/motion_features_test.cpp
  core/contact_event_test.cpp
  core/threshold_detector_test.cpp
  core/distance_detector_test.cpp
  core/changepoints_test.cpp
  core/normalizer_test.cpp
  core/svm_model_test.cpp
  core/fast_svm_predictor_test.cpp
  core/reaction_policy_test.cpp
  core/sha256_test.cpp
  core/model_artifact_test.cpp
  core/training_set_test.cpp
  core/verdict_filter_test.cpp
  core/contact_event_pipeline_test.cpp
)
target_include_directories(cep_core_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_core_tests PRIVATE cep::core cep::analysis GTest::gtest GTest::gtest_main LibSvm::svm nlohmann_json::nlohmann_json cep::build_flags)
target_compile_definitions(cep_core_tests PRIVATE
  CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CEP_REFERENCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/reference")
gtest_discover_tests(cep_core_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# Unit tests of cep::analysis (SPEC §7 metrics, recording statistics, separability).
add_executable(cep_analysis_tests
  support/test_data.cpp
  analysis/evaluation_test.cpp
  analysis/recording_stats_test.cpp
  analysis/separability_test.cpp
)
target_include_directories(cep_analysis_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_analysis_tests PRIVATE cep::analysis cep::core GTest::gtest GTest::gtest_main cep::build_flags)
gtest_discover_tests(cep_analysis_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# Tests of cep::io (files of recordings and artifacts, atomic writes) on a temporary directory.
add_executable(cep_io_tests
  support/test_data.cpp
  support/test_model.cpp
  io/recording_file_test.cpp
  io/artifact_file_test.cpp
  io/dataset_directory_test.cpp
)
target_include_directories(cep_io_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_io_tests PRIVATE cep::io cep::core GTest::gtest GTest::gtest_main LibSvm::svm
  nlohmann_json::nlohmann_json cep::build_flags)
gtest_discover_tests(cep_io_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# End-to-end tests of the offline CLI: run build/bin/cep on real files.
add_executable(cep_cli_tests
  support/test_data.cpp
  support/test_model.cpp
  client/cli_test.cpp
)
target_include_directories(cep_cli_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_cli_tests PRIVATE cep::core cep::io GTest::gtest GTest::gtest_main cep::build_flags)
target_compile_definitions(cep_cli_tests PRIVATE
  CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(cep_cli_tests cep)
gtest_discover_tests(cep_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# Tests of the MuJoCo twin (cep::sim), one file per source file.
add_executable(cep_sim_tests
  sim/scenario_test.cpp
  sim/trajectory_test.cpp
  sim/mjcf_builder_test.cpp
  sim/controller_test.cpp
  sim/sensing_test.cpp
  sim/twin_test.cpp
  sim/recording_plot_test.cpp
  sim/kinematics_test.cpp
  sim/clearance_test.cpp
  sim/dataset_test.cpp
  sim/cli_test.cpp
)
target_include_directories(cep_sim_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_sim_tests PRIVATE cep::sim cep::core cep::io GTest::gtest GTest::gtest_main mujoco::mujoco
  nlohmann_json::nlohmann_json cep::build_flags)
target_compile_definitions(cep_sim_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(cep_sim_tests cep-sim)
gtest_discover_tests(cep_sim_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# Tests of the model registry (cep::registry): real SQLite files in a temporary directory
# and :memory: databases, including a child process killed in the middle of a transaction.
add_executable(cep_registry_tests
  registry/sqlite_test.cpp
  registry/registry_test.cpp
)
target_include_directories(cep_registry_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_registry_tests PRIVATE cep::registry cep::core GTest::gtest GTest::gtest_main
  SQLite::SQLite3 cep::build_flags)
target_compile_definitions(cep_registry_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(cep_registry_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# Tests of the service edge (cep::rpc): statuses, token files, the Authenticator and TLS/mTLS
# over real gRPC on 127.0.0.1, with certificates the `openssl` command makes in the test.
add_executable(cep_rpc_tests
  rpc/status_test.cpp
  rpc/auth_test.cpp
  rpc/tls_test.cpp
)
target_include_directories(cep_rpc_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_rpc_tests PRIVATE cep::rpc cep::proto cep::registry cep::core GTest::gtest GTest::gtest_main
  cep::build_flags)
gtest_discover_tests(cep_rpc_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# Tests of the trainer (cep::trainer), one file per source file.
add_executable(cep_trainer_tests
  support/test_data.cpp
  trainer/labelling_test.cpp
  trainer/cross_validation_test.cpp
  trainer/feature_ranking_test.cpp
  trainer/report_test.cpp
  trainer/training_spec_test.cpp
  trainer/training_job_test.cpp
  trainer/replay_test.cpp
  trainer/registry_job_control_test.cpp
)
target_include_directories(cep_trainer_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_trainer_tests PRIVATE cep::trainer cep::registry cep::core GTest::gtest GTest::gtest_main
  nlohmann_json::nlohmann_json cep::build_flags)
target_compile_definitions(cep_trainer_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
gtest_discover_tests(cep_trainer_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# End-to-end tests of the trainer service: a real `cep-trainer serve` process on 127.0.0.1
# with a real SQLite file, driven through the generated gRPC stubs; and every error path
# against an in-process server (SQLite for writing behind the registry's back); tokens, TLS and
# mTLS (certificates made by `openssl` in the test), and the services hosted by another server.
add_executable(cep_trainer_service_tests
  support/test_data.cpp
  trainer/trainer_service_test.cpp
  trainer/trainer_service_errors_test.cpp
  trainer/trainer_services_auth_test.cpp
  trainer/training_spec_service_test.cpp
)
target_include_directories(cep_trainer_service_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_trainer_service_tests PRIVATE cep::trainer_service cep::rpc cep::proto cep::registry cep::core
  GTest::gtest GTest::gtest_main SQLite::SQLite3 cep::build_flags)
target_compile_definitions(cep_trainer_service_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(cep_trainer_service_tests cep-trainer)
gtest_discover_tests(cep_trainer_service_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# End-to-end tests of the `cep-trainer` CLI (batch mode and registry administration) on real
# files: recordings written to a temporary directory, a real SQLite registry.
add_executable(cep_trainer_cli_tests
  support/test_data.cpp
  trainer/trainer_cli_test.cpp
)
target_include_directories(cep_trainer_cli_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_trainer_cli_tests PRIVATE cep::trainer cep::registry cep::core cep::io GTest::gtest GTest::gtest_main
  nlohmann_json::nlohmann_json cep::build_flags)
target_compile_definitions(cep_trainer_cli_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(cep_trainer_cli_tests cep-trainer)
gtest_discover_tests(cep_trainer_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# Source checks (tools/checks/): cep::core stays free of I/O, threads, clocks, the global random
# state and logging; and the checks themselves flag what they exist to flag.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME Checks.CorePurity
  COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tools/checks/core_purity.py ${PROJECT_SOURCE_DIR}/core
          ${PROJECT_SOURCE_DIR}/tools/checks/core_allowlist.txt)
add_test(NAME Checks.SelfTest COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/checks/checks_test.py)
# No function of the trainer, the twin or the CLIs is longer than 120 lines.
add_test(NAME Checks.FunctionLengths
  COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tools/checks/function_lengths.py --max 120 --top 5
          ${PROJECT_SOURCE_DIR}/trainer ${PROJECT_SOURCE_DIR}/sim ${PROJECT_SOURCE_DIR}/client)
# The components include each other's headers only downwards (docs/architecture.md).
add_test(NAME Checks.Layers COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tools/checks/layers.py ${PROJECT_SOURCE_DIR})

# Tests of cep::server: sessions as a unit; the Monitor service over real loopback gRPC with a
# real SQLite registry (server = core, bad input, hot swap, health, reflection, metrics).
# gRPC's standard health and reflection protocols, for clients in the tests (Debian ships
# their server side only).
set(cep_grpc_std_dir ${CMAKE_CURRENT_BINARY_DIR}/grpc_std)
set(cep_grpc_std_sources)
foreach(name grpc/health/v1/health grpc/reflection/v1alpha/reflection)
  set(out ${cep_grpc_std_dir}/${name})
  add_custom_command(
    OUTPUT ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h
    COMMAND ${CMAKE_COMMAND} -E make_directory ${cep_grpc_std_dir}
    COMMAND ${CEP_PROTOC} --proto_path=${CMAKE_CURRENT_SOURCE_DIR}/server/proto --cpp_out=${cep_grpc_std_dir}
      --grpc_out=${cep_grpc_std_dir} --plugin=protoc-gen-grpc=${CEP_GRPC_CPP_PLUGIN}
      ${CMAKE_CURRENT_SOURCE_DIR}/server/proto/${name}.proto
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/proto/${name}.proto
    COMMENT "protoc ${name}.proto (tests)"
    VERBATIM)
  list(APPEND cep_grpc_std_sources ${out}.pb.cc ${out}.grpc.pb.cc)
endforeach()
add_library(cep_grpc_std_test_protos STATIC ${cep_grpc_std_sources})
target_include_directories(cep_grpc_std_test_protos SYSTEM PUBLIC ${cep_grpc_std_dir})
target_link_libraries(cep_grpc_std_test_protos PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(cep_grpc_std_test_protos PRIVATE -w)

add_executable(cep_server_tests
  support/test_data.cpp
  support/test_model.cpp
  server/server_fixture.cpp
  server/monitor_stream_test.cpp
  server/monitor_errors_test.cpp
  server/hot_swap_test.cpp
  server/server_security_test.cpp
  server/operator_resume_test.cpp
)
target_include_directories(cep_server_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/server/src)
target_link_libraries(cep_server_tests PRIVATE cep::server cep::rpc cep::proto cep_grpc_std_test_protos cep::registry cep::core
  gRPC::grpc++ GTest::gtest GTest::gtest_main LibSvm::svm nlohmann_json::nlohmann_json cep::build_flags)
target_compile_definitions(cep_server_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(cep_server_tests cep-trainer cep-server)
gtest_discover_tests(cep_server_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The robot daemon (client/robotd): the watchdog on a hand-driven clock; the daemon with a
# recording as the robot against a real ClassifierServer on 127.0.0.1 (started and stopped by
# the tests, as in tests/server).
add_executable(cep_robotd_tests
  support/test_data.cpp
  support/test_model.cpp
  server/server_fixture.cpp
  robotd/watchdog_test.cpp
  robotd/robot_daemon_test.cpp
)
target_include_directories(cep_robotd_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_robotd_tests PRIVATE cep::robotd cep::server cep::rpc cep::proto cep::registry cep::core
  gRPC::grpc++ GTest::gtest GTest::gtest_main LibSvm::svm nlohmann_json::nlohmann_json cep::build_flags)
gtest_discover_tests(cep_robotd_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The operator's commands of `cep` (client/cli/operator.cpp) against a real ClassifierServer.
add_executable(cep_operator_tests
  support/test_data.cpp
  support/test_model.cpp
  server/server_fixture.cpp
  client/operator_test.cpp
)
target_include_directories(cep_operator_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_operator_tests PRIVATE cep::server cep::rpc cep::proto cep::registry cep::core
  gRPC::grpc++ GTest::gtest GTest::gtest_main LibSvm::svm nlohmann_json::nlohmann_json cep::build_flags)
target_compile_definitions(cep_operator_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(cep_operator_tests cep)
gtest_discover_tests(cep_operator_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# cep-robotd, cep-server, cep-sim and cep-trainer as processes on 127.0.0.1: the closed loop
# with the twin and the server killed or frozen mid-run.
add_executable(cep_robotd_process_tests robotd/robotd_process_test.cpp)
target_include_directories(cep_robotd_process_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cep_robotd_process_tests PRIVATE cep::proto cep::core gRPC::grpc++ GTest::gtest GTest::gtest_main
  nlohmann_json::nlohmann_json cep::build_flags)
target_compile_definitions(cep_robotd_process_tests PRIVATE CEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CEP_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(cep_robotd_process_tests cep-robotd cep-server cep-sim cep-trainer)
gtest_discover_tests(cep_robotd_process_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The load generator of the classifier server (bench/load): unit tests of its schedule,
# percentiles and replay layout; cep-load against cep-echo-server and against cep-server (with a
# model cep-trainer trains on data/samples), real servers on 127.0.0.1 that the tests start and
# stop; and the Python client (client/python/cep_stream.py, run with Debian's /usr/bin/python3,
# which has python3-grpcio, on the stubs of build/python) against the same two servers.
if(CEP_BUILD_BENCH)
  add_executable(cep_bench_load_tests bench_load/load_support_test.cpp)
  target_link_libraries(cep_bench_load_tests PRIVATE cep_load_support cep::core GTest::gtest GTest::gtest_main cep::build_flags)
  gtest_discover_tests(cep_bench_load_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
  # The driver tests run these programs; building the unit tests builds them.
  add_dependencies(cep_bench_load_tests cep-load cep-echo-server cep-server cep-trainer cep_python_stubs)
  add_test(NAME BenchLoad.CepLoad
    COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/bench_load/cep_load_test.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
  set_tests_properties(BenchLoad.CepLoad PROPERTIES TIMEOUT 300 LABELS bench_load)

  find_program(CEP_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
  add_test(NAME PythonClient.CepStream
    COMMAND ${CEP_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/cep_stream_test.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
            ${CMAKE_BINARY_DIR}/python)
  set_tests_properties(PythonClient.CepStream PROPERTIES TIMEOUT 300 LABELS python)
endif()
