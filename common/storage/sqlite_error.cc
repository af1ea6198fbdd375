#include "common/storage/sqlite_error.h"

#include <sqlite3.h>

#include <string>

#include "absl/strings/str_cat.h"
#include "common/util/structured_log.h"

namespace taaco {

absl::Status SqliteError(sqlite3* db, int rc, absl::string_view sql) {
  const int primary = rc & 0xff;
  Log(LogLevel::kWarning, "sqlite_error",
      {{"code", absl::StrCat(rc)},
       {"error", db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc)},
       {"sql", std::string(sql.substr(0, 200))}});
  const std::string message = absl::StrCat("storage: ", sqlite3_errstr(rc));
  switch (primary) {
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
    case SQLITE_IOERR:
    case SQLITE_FULL:
    case SQLITE_CANTOPEN:
    case SQLITE_READONLY:
    case SQLITE_NOMEM:
    case SQLITE_PROTOCOL:
      return absl::UnavailableError(message);
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return absl::DataLossError(message);
    default:
      return absl::InternalError(message);
  }
}

}  // namespace taaco
