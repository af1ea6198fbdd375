#ifndef TAACO_COMMON_STORAGE_SQL_PLACEHOLDERS_H_
#define TAACO_COMMON_STORAGE_SQL_PLACEHOLDERS_H_

#include <cstddef>
#include <vector>

#include "absl/strings/string_view.h"

namespace taaco {

// A '?' in SQL the stores write, with the number after it ("?3": 3; a bare
// '?': 0). The stores' SQL has no '?' inside literals.
struct SqlPlaceholder {
  size_t position = 0;  // of the '?'
  size_t length = 0;    // the '?' and its digits
  int number = 0;
};

// Every placeholder of `sql`, in order.
std::vector<SqlPlaceholder> FindSqlPlaceholders(absl::string_view sql);

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_SQL_PLACEHOLDERS_H_
