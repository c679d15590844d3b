# Test-only helpers. The allocation counter is an OBJECT library so that its operator new/delete
# replacements are always linked into a test, never dropped by the linker as an unused archive
# member.
add_library(flyvo_alloc_counter OBJECT alloc_counter.cpp)
add_library(flyvo::alloc_counter ALIAS flyvo_alloc_counter)
target_include_directories(flyvo_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flyvo_alloc_counter PRIVATE flyvo::options)

# Client of the independent MAVLink decoder (tests/output/mavlink_decoder, node-mavlink).
add_library(flyvo_mavlink_decoder_client INTERFACE)
add_library(flyvo::mavlink_decoder_client ALIAS flyvo_mavlink_decoder_client)
target_include_directories(flyvo_mavlink_decoder_client INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(flyvo_mavlink_decoder_client INTERFACE
  FLYVO_MAVLINK_DECODER_DIR="${PROJECT_SOURCE_DIR}/tests/output/mavlink_decoder")
