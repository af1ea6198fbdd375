#ifndef TAACO_COMMON_STORAGE_SQLITE_ERROR_H_
#define TAACO_COMMON_STORAGE_SQLITE_ERROR_H_

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

struct sqlite3;

namespace taaco {

// The status of a failed SQLite call `rc` on `db` running `sql`. Clients
// may see the message, so it names only SQLite's generic reason ("storage:
// database or disk is full"), never the statement or the schema; the full
// error with the statement goes to the log. Codes: a full disk, I/O errors,
// busy or read-only files are UNAVAILABLE (try again later, nothing was
// stored); a corrupt file is DATA_LOSS; the rest INTERNAL.
absl::Status SqliteError(sqlite3* db, int rc, absl::string_view sql);

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_SQLITE_ERROR_H_
