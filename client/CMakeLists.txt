# Operator-side programs. `cep` is the offline CLI for people who work with recordings.
add_executable(cep
  cli/main.cpp
  cli/commands.cpp
  cli/demo.cpp
  cli/analysis.cpp
)
target_link_libraries(cep PRIVATE cep::core cep::analysis cep::io CLI11::CLI11 nlohmann_json::nlohmann_json cep::build_flags)

# The robot-side daemon `cep-robotd` and its library cep::robotd.
add_subdirectory(robotd)
