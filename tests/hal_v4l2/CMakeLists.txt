flyvo_add_test(test_hal_common SOURCES test_hal_common.cpp LIBS flyvo::hal_common LABELS hal)
flyvo_add_test(test_hal_v4l2 SOURCES test_v4l2_camera.cpp fake_v4l2_device.cpp
               LIBS flyvo::hal_v4l2 flyvo::alloc_counter LABELS hal)
target_include_directories(test_hal_v4l2 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
