# cep::robotd — the robot-side daemon: a robot's stream to cep-server (MonitorLink), the
# fail-safe watchdog and the control loop (RobotDaemon), a recording replayed as a robot.
# It needs no simulator: `cep-robotd` adds the MuJoCo twin at the edge (docs/robotd.md).
add_library(cep_robotd STATIC
  src/watchdog.cpp
  src/monitor_link.cpp
  src/robot_daemon.cpp
  src/replay_robot.cpp
)
add_library(cep::robotd ALIAS cep_robotd)
target_include_directories(cep_robotd PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_robotd
  PUBLIC cep::core cep::rpc
  PRIVATE cep::proto gRPC::grpc++ spdlog::spdlog Threads::Threads cep::build_flags)

add_executable(cep-robotd cli/main.cpp cli/twin_session.cpp)
target_link_libraries(cep-robotd PRIVATE cep::robotd cep::sim cep::io cep::rpc CLI11::CLI11 spdlog::spdlog
  nlohmann_json::nlohmann_json cep::build_flags)
