if(TARGET flyvo::hal_aravis)
  # In-process fake camera: no network.
  flyvo_add_test(test_hal_aravis SOURCES test_aravis_fake.cpp
                 LIBS flyvo::hal_aravis flyvo::alloc_counter LABELS hal)
  # GigE Vision simulator over UDP; each test process runs in a network namespace of its own.
  # Nothing here depends on the delivery rate (bench/hal/bench_aravis_gv measures that), so it
  # runs alongside the other tests.
  flyvo_add_test(test_hal_aravis_gv SOURCES test_aravis_gv.cpp
                 LIBS flyvo::hal_aravis flyvo::hal_common LABELS hal)

  # flyvo-capture end to end, recording from the in-process fake.
  if(TARGET flyvo-capture)
    flyvo_add_test(test_hal_capture_tool SOURCES test_capture_tool.cpp LIBS flyvo::camera flyvo::io LABELS hal)
    flyvo_test_runs_binary(test_hal_capture_tool flyvo-capture FLYVO_CAPTURE_BIN)
  endif()

  # flyvo-capture records the GigE simulator (in the test's own network namespace), then
  # flyvo-replay reads the folder back: the real binaries, end to end.
  if(TARGET flyvo-capture AND TARGET flyvo-replay)
    flyvo_add_test(test_hal_capture_roundtrip SERIAL SOURCES test_capture_roundtrip.cpp
                   LIBS flyvo::camera flyvo::io flyvo::hal_common flyvo::opencv_core flyvo::opencv_imgcodecs
                   LABELS hal)
    target_compile_definitions(test_hal_capture_roundtrip PRIVATE FLYVO_CAPTURE_BIN="$<TARGET_FILE:flyvo-capture>"
                               FLYVO_REPLAY_BIN="$<TARGET_FILE:flyvo-replay>")
    add_dependencies(test_hal_capture_roundtrip flyvo-capture flyvo-replay)
  endif()
endif()
