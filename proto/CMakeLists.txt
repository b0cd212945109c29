# groomlight.v1: protobuf messages and gRPC stubs, generated at build time into the build tree.
set(_protos blobs captures jobs)
set(_out "${CMAKE_CURRENT_BINARY_DIR}/gen")
set(_srcs)
foreach(p IN LISTS _protos)
  set(_base "${_out}/groomlight/v1/${p}")
  list(APPEND _srcs "${_base}.pb.cc" "${_base}.grpc.pb.cc")
  add_custom_command(
    OUTPUT "${_base}.pb.cc" "${_base}.pb.h" "${_base}.grpc.pb.cc" "${_base}.grpc.pb.h"
    COMMAND ${CMAKE_COMMAND} -E make_directory "${_out}"
    COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --cpp_out=${_out} --grpc_out=${_out}
            --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
            ${CMAKE_CURRENT_SOURCE_DIR}/groomlight/v1/${p}.proto
    DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/groomlight/v1/${p}.proto"
    COMMENT "protoc groomlight/v1/${p}.proto")
endforeach()
add_library(groomlight_proto ${_srcs})
add_library(groomlight::proto ALIAS groomlight_proto)
target_include_directories(groomlight_proto PUBLIC "${_out}")
target_link_libraries(groomlight_proto PUBLIC gRPC::grpc++ protobuf::libprotobuf)
