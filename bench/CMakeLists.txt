# The benchmarks share tests/support (data folder, thread pinning, the default camera), also in
# a build without the tests.
if(NOT TARGET flyvo::test_support)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/support ${CMAKE_CURRENT_BINARY_DIR}/support)
endif()
flyvo_add_subfolders()
