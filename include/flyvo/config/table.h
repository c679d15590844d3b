#pragma once
// A whole document's keys as one flat table: visiting the document's descriptions (see
// param.h) with a Table records every key's full path, its description and where its value
// lives. The YAML reader fills the values through it and marks where each was set; the
// printer writes them back. Start-up only: the table allocates.

#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

#include "flyvo/config/param.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::config {

// An enum field, read and written as the index of its name in Param::choices.
struct EnumField {
  void* field = nullptr;
  int (*get)(const void* field) = nullptr;
  void (*set)(void* field, int index) = nullptr;
};

using Field = std::variant<int*, std::int64_t*, float*, double*, bool*, std::string*, EnumField, SE3*>;

struct Entry {
  std::string key;  // the full dotted path
  Param param;
  Field field;
  bool set = false;  // given by the document
  int line = -1;     // where (0-based), when set
  int column = -1;
};

class Table {
 public:
  template <class T>
  requires(!std::is_enum_v<T>) void operator()(T& field, const Param& p) { add(p, Field(&field)); }
  template <class E>
  requires std::is_enum_v<E>
  void operator()(E& field, const Param& p) {
    EnumField e;
    e.field = &field;
    e.get = [](const void* f) { return static_cast<int>(*static_cast<const E*>(f)); };
    e.set = [](void* f, int index) { *static_cast<E*>(f) = static_cast<E>(index); };
    add(p, Field(e));
  }
  // Rules are validate()'s; the table has no use for them.
  template <class... Args>
  void rule(bool, const char*, Args...) {}
  template <class C>
  void section(const char* name, C& sub) {
    const std::size_t size = prefix_.size();
    prefix_ += name;
    prefix_ += '.';
    visitParams(*this, sub);
    prefix_.resize(size);
  }

  Entry* find(std::string_view key);
  const Entry* find(std::string_view key) const;
  // Some key lies below `prefix` (a section of the document).
  bool isSection(std::string_view prefix) const;
  std::vector<Entry>& entries() { return entries_; }
  const std::vector<Entry>& entries() const { return entries_; }

 private:
  void add(const Param& p, Field field);

  std::string prefix_;
  std::vector<Entry> entries_;
};

// "path:line:column" (1-based), or "path" without a line.
std::string at(const std::string& path, int line, int column);
// "path:line:column: key: what".
Status keyError(const std::string& path, int line, int column, const std::string& key, const std::string& what);
Status keyError(const std::string& path, const Entry& entry, const std::string& what);

// A validate() message names the field it means ("TrackerConfig.align.max_level = 4 ..."):
// each alias says which document key prefix a struct's message prefix stands for.
struct Alias {
  std::string_view struct_prefix;  // "TrackerConfig."
  std::string_view key_prefix;     // "tracker."
};
// The message pointed at that key's line (or, for a default, telling which key to set); a
// message that names no key gets the path only.
Status locate(const Status& s, const Table& table, const std::string& path, std::initializer_list<Alias> aliases);

// Every entry whose scope is 0 or meets `scope`, as YAML that the reader reads back, each
// key's range (or choices), unit and help as a comment.
std::string formatYaml(const Table& table, unsigned scope, const std::string& header);

}  // namespace flyvo::config
