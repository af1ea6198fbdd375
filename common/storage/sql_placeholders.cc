#include "common/storage/sql_placeholders.h"

#include <cctype>

#include "absl/strings/numbers.h"

namespace taaco {

std::vector<SqlPlaceholder> FindSqlPlaceholders(absl::string_view sql) {
  std::vector<SqlPlaceholder> placeholders;
  for (size_t i = 0; i < sql.size(); ++i) {
    if (sql[i] != '?') continue;
    size_t end = i + 1;
    while (end < sql.size() &&
           std::isdigit(static_cast<unsigned char>(sql[end]))) {
      ++end;
    }
    SqlPlaceholder placeholder{.position = i, .length = end - i};
    if (end > i + 1) {
      (void)absl::SimpleAtoi(sql.substr(i + 1, end - i - 1),
                             &placeholder.number);
    }
    placeholders.push_back(placeholder);
    i = end - 1;
  }
  return placeholders;
}

}  // namespace taaco
