# cep::proto — the generated protobuf messages and gRPC stubs of proto/cep/v1/*.proto.
# Consumers include "cep/v1/trainer.grpc.pb.h" etc. The generated code is compiled without
# CEP's warning flags (it is not ours to fix), and its include directory is a SYSTEM one for
# consumers, so -Werror in CEP targets does not trip over protoc's output.
find_program(CEP_PROTOC protoc REQUIRED)
find_program(CEP_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(CEP_PROTO_NAMES common trainer registry monitor)
set(CEP_PROTO_SRC_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(CEP_PROTO_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})

set(cep_proto_files)
set(cep_proto_generated)
foreach(name IN LISTS CEP_PROTO_NAMES)
  list(APPEND cep_proto_files ${CEP_PROTO_SRC_DIR}/cep/v1/${name}.proto)
endforeach()
foreach(name IN LISTS CEP_PROTO_NAMES)
  set(out ${CEP_PROTO_OUT_DIR}/cep/v1/${name})
  set(generated ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${generated}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CEP_PROTO_OUT_DIR}
    COMMAND ${CEP_PROTOC}
      --proto_path=${CEP_PROTO_SRC_DIR}
      --cpp_out=${CEP_PROTO_OUT_DIR}
      --grpc_out=${CEP_PROTO_OUT_DIR}
      --plugin=protoc-gen-grpc=${CEP_GRPC_CPP_PLUGIN}
      ${CEP_PROTO_SRC_DIR}/cep/v1/${name}.proto
    # A message type may come from any of the files (imports), so each output depends on all.
    DEPENDS ${cep_proto_files} ${CEP_PROTOC} ${CEP_GRPC_CPP_PLUGIN}
    COMMENT "protoc cep/v1/${name}.proto"
    VERBATIM)
  list(APPEND cep_proto_generated ${generated})
endforeach()

add_library(cep_proto STATIC ${cep_proto_generated})
add_library(cep::proto ALIAS cep_proto)
target_include_directories(cep_proto SYSTEM PUBLIC ${CEP_PROTO_OUT_DIR})
target_link_libraries(cep_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# The generated code compiles warning-free with the compiler's defaults; silence what it
# triggers anyway so a future protoc cannot break a -Werror build of CEP.
target_compile_options(cep_proto PRIVATE -w)

# Python stubs of the same protos for client/python (Debian's python3-protobuf and
# python3-grpcio): build/python/cep/v1/<name>_pb2.py and <name>_pb2_grpc.py, part of `all`.
# protoc's own Python generator and Debian's grpc_python_plugin match python3-protobuf 4.21;
# grpc_tools.protoc from pip would be too old.
find_program(CEP_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
set(CEP_PYTHON_OUT_DIR ${CMAKE_BINARY_DIR}/python)
set(cep_python_generated)
foreach(name IN LISTS CEP_PROTO_NAMES)
  list(APPEND cep_python_generated ${CEP_PYTHON_OUT_DIR}/cep/v1/${name}_pb2.py ${CEP_PYTHON_OUT_DIR}/cep/v1/${name}_pb2_grpc.py)
endforeach()
add_custom_command(
  OUTPUT ${cep_python_generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CEP_PYTHON_OUT_DIR}
  COMMAND ${CEP_PROTOC}
    --proto_path=${CEP_PROTO_SRC_DIR}
    --python_out=${CEP_PYTHON_OUT_DIR}
    --grpc_python_out=${CEP_PYTHON_OUT_DIR}
    --plugin=protoc-gen-grpc_python=${CEP_GRPC_PYTHON_PLUGIN}
    ${cep_proto_files}
  DEPENDS ${cep_proto_files} ${CEP_PROTOC} ${CEP_GRPC_PYTHON_PLUGIN}
  COMMENT "protoc --python_out cep/v1/*.proto"
  VERBATIM)
add_custom_target(cep_python_stubs ALL DEPENDS ${cep_python_generated})
