flyvo_add_test(test_pipeline SOURCES test_pipeline.cpp
               LIBS flyvo::pipeline flyvo::synth flyvo::eval flyvo::alloc_counter LABELS pipeline)
