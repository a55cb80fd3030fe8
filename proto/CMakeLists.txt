# The DDS types. idlc_generate makes an interface target whose generated .c every consumer would
# compile again; linking it PRIVATE into one static library compiles it once, and services link
# that library (the platform notes' advice).
idlc_generate(TARGET as_proto_idl FILES activesense.idl DEFAULT_EXTENSIBILITY final)
add_library(as_proto STATIC proto.c)
target_link_libraries(as_proto PRIVATE as_proto_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(as_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
