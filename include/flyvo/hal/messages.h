#pragma once
// The backends' messages: configure() lists what it adjusted, errors name the device. These run
// on the configuration and failure paths only, so they may allocate.

#include <string>

#include "flyvo/hal/camera.h"

namespace flyvo::hal {

// printf into a std::string (a message longer than a few hundred characters is cut).
std::string formatText(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

// Appends `note` to a "; "-separated list.
void appendNote(std::string* notes, const std::string& note);

// configure()'s verdict when nothing made the stream invalid: kValid, or kAdjusted with the notes.
ConfigResult adjustedOrValid(std::string notes);

// Clamps config.buffer_count to [min_count, max_count]; a change is noted, naming `backend`.
void clampBufferCount(StreamConfig& config, int min_count, int max_count, const char* backend, std::string* notes);

}  // namespace flyvo::hal
