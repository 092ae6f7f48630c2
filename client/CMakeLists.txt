# Operator-side programs. `cep` is the offline CLI for people who work with recordings.
add_executable(cep
  cli/main.cpp
  cli/commands.cpp
  cli/demo.cpp
)
target_link_libraries(cep PRIVATE cep::core CLI11::CLI11 cep::build_flags)
