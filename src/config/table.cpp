#include "flyvo/config/table.h"

#include <cctype>

namespace flyvo::config {

void Table::add(const Param& p, Field field) {
  Entry e;
  e.key = prefix_ + p.key;
  e.param = p;
  e.field = field;
  entries_.push_back(std::move(e));
}

Entry* Table::find(std::string_view key) {
  for (Entry& e : entries_) {
    if (e.key == key) return &e;
  }
  return nullptr;
}

const Entry* Table::find(std::string_view key) const { return const_cast<Table*>(this)->find(key); }

bool Table::isSection(std::string_view prefix) const {
  for (const Entry& e : entries_) {
    if (e.key.size() > prefix.size() && e.key.compare(0, prefix.size(), prefix) == 0 && e.key[prefix.size()] == '.') {
      return true;
    }
  }
  return false;
}

std::string at(const std::string& path, int line, int column) {
  if (line < 0) return path;
  return path + ":" + std::to_string(line + 1) + ":" + std::to_string(column + 1);
}

Status keyError(const std::string& path, int line, int column, const std::string& key, const std::string& what) {
  return Status(Errc::kInvalid, at(path, line, column) + ": " + key + ": " + what);
}

Status keyError(const std::string& path, const Entry& entry, const std::string& what) {
  return keyError(path, entry.line, entry.column, entry.key, what);
}

Status locate(const Status& s, const Table& table, const std::string& path, std::initializer_list<Alias> aliases) {
  if (s) return s;
  const std::string& m = s.message();
  for (const Alias& alias : aliases) {
    const std::size_t pos = m.find(alias.struct_prefix);
    if (pos == std::string::npos) continue;
    const std::size_t begin = pos + alias.struct_prefix.size();
    std::size_t end = begin;
    while (end < m.size() && (std::isalnum(static_cast<unsigned char>(m[end])) || m[end] == '_' || m[end] == '.')) {
      ++end;
    }
    const std::string key = std::string(alias.key_prefix) + m.substr(begin, end - begin);
    if (const Entry* e = table.find(key)) {
      return Status(Errc::kInvalid, at(path, e->line, e->column) + ": " + key + ": " + m +
                                        (e->set ? "" : " (the default; set " + key + ")"));
    }
  }
  return Status(Errc::kInvalid, path + ": " + m);
}

}  // namespace flyvo::config
