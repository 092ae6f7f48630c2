# Operator-side programs. `cep` is the offline CLI for people who work with recordings, and the
# operator's commands over gRPC (models, sessions, resume).
add_executable(cep
  cli/main.cpp
  cli/commands.cpp
  cli/demo.cpp
  cli/analysis.cpp
  cli/operator.cpp
)
target_link_libraries(cep PRIVATE cep::core cep::analysis cep::io cep::rpc cep::proto gRPC::grpc++ CLI11::CLI11
  nlohmann_json::nlohmann_json cep::build_flags)

# The robot-side daemon `cep-robotd` and its library cep::robotd.
add_subdirectory(robotd)
