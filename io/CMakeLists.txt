# cep::io — the file system at the edges: recordings and model artifacts read from and written
# (atomically) to files, and directories of recordings, for the CLIs, the twin's dataset writer
# and the trainer. cep::core works on bytes and streams only.
add_library(cep_io STATIC
  src/atomic_file.cpp
  src/recording_file.cpp
  src/artifact_file.cpp
  src/dataset_directory.cpp
)
add_library(cep::io ALIAS cep_io)
target_include_directories(cep_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_io PUBLIC cep::core PRIVATE nlohmann_json::nlohmann_json cep::build_flags)
set_target_properties(cep_io PROPERTIES POSITION_INDEPENDENT_CODE ON)
