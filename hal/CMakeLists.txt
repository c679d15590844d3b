# Every hal backend (common, v4l2, aravis, replay) is namespace flyvo::hal, whatever its folder:
# they are implementations of the one hal::Camera interface. Public headers: the interface and
# hal_common's helpers in include/flyvo/hal/, each backend's in include/flyvo/hal/<backend>/.
# The synthetic renderer is a module of its own, flyvo::synth (include/flyvo/synth/).
flyvo_add_subfolders()
