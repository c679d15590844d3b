# Test-only helpers. The allocation counter is an OBJECT library so that its operator new/delete
# replacements are always linked into a test, never dropped by the linker as an unused archive
# member.
add_library(flyvo_alloc_counter OBJECT alloc_counter.cpp)
add_library(flyvo::alloc_counter ALIAS flyvo_alloc_counter)
target_include_directories(flyvo_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flyvo_alloc_counter PRIVATE flyvo::options)
