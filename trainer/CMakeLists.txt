# cep::trainer — from labelled recordings to a published model (thesis Alg. 1, SPEC §5–§6):
# labelling (TBM/DBM), cross-validation over a (log2 C, log2 gamma) grid in parallel, final
# fit, analyses (parameter sweep, MRMR, ReliefF), the HTML report, and the training job that
# publishes into the registry.
add_library(cep_trainer STATIC
  src/labelling.cpp
  src/cross_validation.cpp
  src/feature_ranking.cpp
  src/report.cpp
  src/training_spec.cpp
  src/training_job.cpp
  src/training_analysis.cpp
  src/training_outputs.cpp
  src/replay.cpp
  src/registry_job_control.cpp
)
add_library(cep::trainer ALIAS cep_trainer)
target_include_directories(cep_trainer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_trainer
  PUBLIC cep::core cep::analysis cep::registry
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads cep::build_flags)

# cep-trainer: batch training, registry administration, and (serve) the gRPC trainer service.
add_executable(cep-trainer
  cli/main.cpp
  cli/commands.cpp
  cli/evaluate.cpp
)
target_link_libraries(cep-trainer PRIVATE cep::trainer cep::registry cep::core cep::io CLI11::CLI11
  nlohmann_json::nlohmann_json cep::build_flags)

# The gRPC Trainer and Registry services (proto/cep/v1), used by `cep-trainer serve`:
# TrainerServices registers them on any grpc::ServerBuilder (cep-server hosts them too);
# TrainerServer is the stand-alone host.
add_library(cep_trainer_service STATIC
  src/service_messages.cpp
  src/trainer_services.cpp
  src/trainer_service.cpp
)
add_library(cep::trainer_service ALIAS cep_trainer_service)
target_include_directories(cep_trainer_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_trainer_service
  PUBLIC cep::trainer cep::registry cep::rpc cep::proto
  PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog Threads::Threads cep::build_flags)
target_link_libraries(cep-trainer PRIVATE cep::trainer_service spdlog::spdlog)
