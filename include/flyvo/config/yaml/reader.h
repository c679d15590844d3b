#pragma once
// The YAML reader: fills a Table's fields from a document (the one place that reads YAML).
//
// A problem gives ONE message naming the file, line and column, the key path and what was
// expected: an unknown key (with the nearest known one), a value of the wrong type, a value out
// of its range, a missing input file.
//
// Paths: `${NAME}` expands NAME from ReadOptions::env, the process environment, then
// ReadOptions::fallback; a relative path is then taken relative to the folder of the document,
// so a document and the files it names can travel together.
//
// Nothing here throws: yaml-cpp's exceptions become a Status.

#include <map>
#include <string>

#include "flyvo/config/table.h"
#include "flyvo/core/status.h"

namespace flyvo::config::yaml {

struct ReadOptions {
  std::map<std::string, std::string> env;       // looked up before the process environment
  std::map<std::string, std::string> fallback;  // looked up after it
};

// `path` names the document in messages and its folder anchors relative paths. Each key read
// is marked set, with its line and column.
Status readYaml(const std::string& text, const std::string& path, Table& table, const ReadOptions& options = {});

}  // namespace flyvo::config::yaml
