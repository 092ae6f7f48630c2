# cep::rpc — the service edge shared by every CEP gRPC server (the trainer's services,
# cep-server): cep exceptions become gRPC statuses in one place (status.hpp), named bearer
# tokens and the caller's identity (auth.hpp), TLS and mTLS credentials and the warning for an
# exposed address (tls.hpp), and how a server process waits for SIGINT/SIGTERM (stop_signals.hpp).
find_package(OpenSSL REQUIRED)

add_library(cep_rpc STATIC
  src/status.cpp
  src/auth.cpp
  src/tls.cpp
  src/stop_signals.cpp
)
add_library(cep::rpc ALIAS cep_rpc)
target_include_directories(cep_rpc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_rpc
  PUBLIC cep::core cep::registry gRPC::grpc++
  PRIVATE OpenSSL::SSL OpenSSL::Crypto spdlog::spdlog cep::build_flags)
