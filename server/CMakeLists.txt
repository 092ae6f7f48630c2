# cep::server — the classifier server: robot streams get a verdict and a reaction per frame
# from the registry's active model (cep.v1.Monitor), with hot swap, Watch, health, reflection
# and Prometheus metrics. `cep-server` is its executable (docs/server.md).
# Debian's cpp-httplib is a compiled library (libcpp-httplib.so), not header-only.
find_library(CEP_HTTPLIB_LIBRARY cpp-httplib REQUIRED)

add_library(cep_server STATIC
  src/session.cpp
  src/model_store.cpp
  src/proto_convert.cpp
  src/watch_hub.cpp
  src/stream_reactor.cpp
  src/monitor_service.cpp
  src/classifier_server.cpp
)
add_library(cep::server ALIAS cep_server)
target_include_directories(cep_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(cep_server
  PUBLIC cep::core cep::registry cep::rpc cep::trainer_service
  PRIVATE cep::proto gRPC::grpc++ gRPC::grpc++_reflection ${CEP_HTTPLIB_LIBRARY} spdlog::spdlog Threads::Threads cep::build_flags)

add_executable(cep-server cli/main.cpp)
target_link_libraries(cep-server PRIVATE cep::server CLI11::CLI11 spdlog::spdlog cep::build_flags)
