// Aravis and GLib are not built with ThreadSanitizer: their hand-offs (GAsyncQueue, GThread,
// GCond) are invisible to it, so every buffer an Aravis thread fills and flyvo then reads looks
// like a race. Reports with a frame inside those libraries are suppressed; races between two
// flyvo frames are still reported.
#if defined(__SANITIZE_THREAD__)
extern "C" const char* __tsan_default_suppressions() {
  return "race:libaravis-0.8.so.0\n"
         "race:libglib-2.0.so.0\n"
         "race:libgio-2.0.so.0\n"
         "race:libgobject-2.0.so.0\n";
}
#endif
