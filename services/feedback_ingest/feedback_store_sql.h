#ifndef TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_STORE_SQL_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_STORE_SQL_H_

// What FeedbackStore's two halves share: the batch writer
// (feedback_store_writer.cc) and everything else (feedback_store.cc).
// Not for other users.

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "common/core/domain/task_types.h"

namespace taaco::feedback_store_internal {

inline constexpr char kVocabularySql[] =
    "SELECT vocabulary FROM users WHERE user_id = ?1";

// Queues a retrain of ?1 at time ?2; returns the generation it now has.
inline constexpr char kRetrainBumpSql[] =
    "INSERT INTO retrain_outbox (user_id, generation, requested_unix_ms)"
    " VALUES (?1, 1, ?2) ON CONFLICT (user_id) DO UPDATE SET"
    " generation = retrain_outbox.generation + 1,"
    " requested_unix_ms = excluded.requested_unix_ms"
    " RETURNING generation";

int64_t NowMillis();

// A users row's vocabulary; DATA_LOSS if it does not parse.
absl::StatusOr<Vocabulary> ParseStoredVocabulary(const std::string& user_id,
                                                 const std::string& blob);

}  // namespace taaco::feedback_store_internal

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_STORE_SQL_H_
