#include "flyvo/core/file.h"

#include <filesystem>

namespace flyvo {

Status checkInputFile(const std::string& path, std::string_view what, std::uintmax_t max_bytes) {
  namespace fs = std::filesystem;
  const bool vowel = !what.empty() && std::string_view("aeiou").find(what.front()) != std::string_view::npos;
  const std::string article = vowel ? "an " : "a ";
  const std::string expected = ", expected " + article + std::string(what);
  if (path.empty()) return {Errc::kNotFound, "empty path" + expected};
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::not_found) return {Errc::kNotFound, path + ": no such file" + expected};
  if (ec) return {Errc::kIo, path + ": " + ec.message() + expected};
  if (st.type() == fs::file_type::directory) return {Errc::kInvalid, path + ": is a folder" + expected};
  if (st.type() != fs::file_type::regular) return {Errc::kInvalid, path + ": is not a regular file" + expected};
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) return {Errc::kIo, path + ": " + ec.message()};
  if (size > max_bytes) {
    return {Errc::kInvalid, path + ": " + std::to_string(size) + " bytes, over the " + std::to_string(max_bytes) +
                                "-byte budget of " + article + std::string(what)};
  }
  return Status::ok();
}

}  // namespace flyvo
