flyvo_add_test(test_camera SOURCES test_camera_model.cpp test_calibration.cpp
               LIBS flyvo::camera flyvo::alloc_counter flyvo::opencv_calib3d
                    flyvo::opencv_imgcodecs flyvo::opencv_core
               LABELS unit)
