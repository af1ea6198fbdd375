#ifndef TAACO_COMMON_STORAGE_LOCK_SPACE_H_
#define TAACO_COMMON_STORAGE_LOCK_SPACE_H_

namespace taaco {

// What a named lock (SqlDatabase::TryLock, LockUntilCommit) excludes: the
// work on one key (a user id) of one kind, among every process sharing the
// database. Keys of different spaces never meet. The one list, so that no
// two owners pick the same space.
enum class LockSpace {
  // Changing a user's feedback rows, vocabulary and numbering
  // (feedback-ingest).
  kUserFeedback,
  // Sending a user's retrain from the outbox (feedback-ingest).
  kRetrainClaim,
  // Numbering a new version of a user's model (personalization).
  kModelVersions,
  // Training a user's model (personalization).
  kTrainingLease,
};

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_LOCK_SPACE_H_
