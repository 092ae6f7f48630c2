# cep::registry — the model registry on SQLite (recordings, task references, jobs, models,
# audit log). Used by the trainer (writes) and the classifier server (reads).
add_library(cep_registry STATIC
  src/sqlite.cpp
  src/registry.cpp
)
add_library(cep::registry ALIAS cep_registry)
target_include_directories(cep_registry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_registry
  PUBLIC cep::core
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json cep::build_flags)
