# cep::sim — the MuJoCo twin of a 7-DoF cobot (robot, world, control, sensing, scenarios).
add_library(cep_sim STATIC
  src/scenario.cpp
  src/trajectory.cpp
  src/mjcf_builder.cpp
  src/controller.cpp
  src/sensing.cpp
  src/arm_contacts.cpp
  src/clearance.cpp
  src/twin.cpp
  src/recording_plot.cpp
  src/kinematics.cpp
  src/dataset.cpp
  src/dataset_paper.cpp
  src/dataset_paper_collisions.cpp
  src/dataset_paper_tasks.cpp
  src/dataset_painting.cpp
  src/dataset_writer.cpp
)
add_library(cep::sim ALIAS cep_sim)
# No fused multiply-add contraction in the twin: with -march=native the compiler would contract
# a*b+c differently when code moves between translation units, and a recording's contact
# dynamics grow that last-digit difference into different bytes. Off, a dataset depends on the
# source and the CPU's vector width only, not on how the planner's code is laid out.
target_compile_options(cep_sim PRIVATE -ffp-contract=off)
target_include_directories(cep_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_sim
  PUBLIC cep::core
  PRIVATE cep::io mujoco::mujoco Eigen3::Eigen nlohmann_json::nlohmann_json cep::build_flags)

# cep-sim: run scenarios, build datasets, plot recordings, the arm's kinematics (pose).
add_executable(cep-sim
  cli/main.cpp
  cli/pose_command.cpp
)
target_link_libraries(cep-sim PRIVATE cep::sim cep::core cep::io CLI11::CLI11 nlohmann_json::nlohmann_json cep::build_flags)
