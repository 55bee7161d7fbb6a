# posecast_proto: C++ generated from proto/posecast/v1/*.proto (protoc + grpc_cpp_plugin), the
# only wire contract. Generated code only: the server (server/service) and the client SDK link it.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_program(POSECAST_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
if(TARGET protobuf::protoc)
  set(POSECAST_PROTOC $<TARGET_FILE:protobuf::protoc>)
else()
  set(POSECAST_PROTOC ${Protobuf_PROTOC_EXECUTABLE})
endif()

set(POSECAST_PROTO_FILES types control stream)
set(POSECAST_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${POSECAST_PROTO_OUT})
set(POSECAST_PROTO_SOURCES "")
set(POSECAST_PROTO_HEADERS "")
foreach(name ${POSECAST_PROTO_FILES})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/posecast/v1/${name}.proto)
  set(base ${POSECAST_PROTO_OUT}/posecast/v1/${name})
  set(outs ${base}.pb.cc ${base}.pb.h ${base}.grpc.pb.cc ${base}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outs}
    COMMAND ${POSECAST_PROTOC}
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${POSECAST_PROTO_OUT}
      --grpc_out=${POSECAST_PROTO_OUT}
      --plugin=protoc-gen-grpc=${POSECAST_GRPC_CPP_PLUGIN}
      ${src}
    DEPENDS ${src}
    COMMENT "protoc posecast/v1/${name}.proto"
    VERBATIM)
  list(APPEND POSECAST_PROTO_SOURCES ${base}.pb.cc ${base}.grpc.pb.cc)
  list(APPEND POSECAST_PROTO_HEADERS ${base}.pb.h ${base}.grpc.pb.h)
endforeach()

add_library(posecast_proto STATIC ${POSECAST_PROTO_SOURCES} ${POSECAST_PROTO_HEADERS})
# Generated code is not held to the project's warning flags (posecast_options is not linked).
target_include_directories(posecast_proto SYSTEM PUBLIC
  $<BUILD_INTERFACE:${POSECAST_PROTO_OUT}>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(posecast_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_features(posecast_proto PUBLIC cxx_std_20)
set_target_properties(posecast_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Where the .proto sources and generated headers are, for install rules (client SDK).
set(POSECAST_PROTO_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "")
set(POSECAST_PROTO_GENERATED_DIR ${POSECAST_PROTO_OUT} CACHE INTERNAL "")
