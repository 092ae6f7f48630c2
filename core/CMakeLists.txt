# cep::core — the pure Contact Event Pipeline: what runs on a robot stream or builds a model.
# Types, recordings (CSV on streams), features, detectors, changepoints, normalisation, SVM,
# reaction policy, model artifact (bytes), the per-stream pipeline. No file system, gRPC,
# SQLite, logging, threads or clocks here (tests/checks: CorePurity).
add_library(cep_core STATIC
  src/frame.cpp
  src/frame_layout.cpp
  src/recording.cpp
  src/name_rule.cpp
  src/json_unique.cpp
  src/recording_csv.cpp
  src/feature_extractor.cpp
  src/motion_features.cpp
  src/contact_event.cpp
  src/threshold_detector.cpp
  src/distance_detector.cpp
  src/changepoints.cpp
  src/normalizer.cpp
  src/svm_model.cpp
  src/fast_svm_predictor.cpp
  src/reaction_policy.cpp
  src/sha256.cpp
  src/model_artifact.cpp
  src/training_set.cpp
  src/verdict_filter.cpp
  src/contact_event_pipeline.cpp
)
add_library(cep::core ALIAS cep_core)
target_include_directories(cep_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_core
  PUBLIC nlohmann_json::nlohmann_json
  PRIVATE Eigen3::Eigen LibSvm::svm cep::build_flags)
set_target_properties(cep_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
