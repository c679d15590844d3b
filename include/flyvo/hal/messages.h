#pragma once
// The backends' messages: configure() lists what it adjusted, errors name the device. These run
// on the configuration and failure paths only, so they may allocate.

#include <string>

namespace flyvo::hal {

// printf into a std::string (a message longer than a few hundred characters is cut).
std::string formatText(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

// Appends `note` to a "; "-separated list.
void appendNote(std::string* notes, const std::string& note);

}  // namespace flyvo::hal
