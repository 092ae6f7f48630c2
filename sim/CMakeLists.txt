# cep::sim — the MuJoCo twin of a 7-DoF cobot (robot, world, control, sensing, scenarios).
add_library(cep_sim STATIC
  src/scenario.cpp
  src/trajectory.cpp
  src/mjcf_builder.cpp
  src/controller.cpp
  src/sensing.cpp
  src/twin.cpp
  src/recording_plot.cpp
  src/dataset.cpp
)
add_library(cep::sim ALIAS cep_sim)
target_include_directories(cep_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_sim
  PUBLIC cep::core
  PRIVATE mujoco::mujoco Eigen3::Eigen nlohmann_json::nlohmann_json cep::build_flags)

# cep-sim: run scenarios, build datasets, plot recordings.
add_executable(cep-sim
  cli/main.cpp
)
target_link_libraries(cep-sim PRIVATE cep::sim cep::core CLI11::CLI11 cep::build_flags)
