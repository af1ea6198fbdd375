// ThreadSanitizer builds only: Debian's Abseil is not built with TSan, so
// TSan cannot see absl::Mutex or absl::Notification synchronize (they are
// atomics and futexes inside the uninstrumented library) and would report
// every access they guard as a race. The linker routes our calls to them
// through these wrappers (-Wl,--wrap=..., set by CMake with
// TAACO_SANITIZE=thread), which tell TSan the happens-before edges the real
// functions create: a lock acquires what the last unlock released, a wait
// acquires what a notification released.
#include <sanitizer/tsan_interface.h>

#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"

// The real functions, by their mangled names (Debian's inline namespace).
#define TAACO_MUTEX(name) "_ZN4absl7debian35Mutex" name
#define TAACO_NOTIFICATION(name) "_ZN4absl7debian312Notification" name
#define TAACO_CONST_NOTIFICATION(name) "_ZNK4absl7debian312Notification" name

namespace {

// Abseil evaluates an Await's condition inside the library, on the waiting
// thread or on one that unlocks, with the mutex held: the condition's
// reads are ordered by the mutex, which TSan is told here by a condition
// that wraps the caller's.
struct AnnotatedCondition {
  absl::Mutex* mutex;
  const absl::Condition* condition;
};

bool EvaluateAnnotated(AnnotatedCondition* annotated) {
  __tsan_acquire(annotated->mutex);
  const bool holds = annotated->condition->Eval();
  __tsan_release(annotated->mutex);
  return holds;
}

}  // namespace

extern "C" {

void RealLock(absl::Mutex*) __asm__("__real_" TAACO_MUTEX("4LockEv"));
void RealUnlock(absl::Mutex*) __asm__("__real_" TAACO_MUTEX("6UnlockEv"));
void RealReaderLock(absl::Mutex*) __asm__(
    "__real_" TAACO_MUTEX("10ReaderLockEv"));
void RealReaderUnlock(absl::Mutex*) __asm__(
    "__real_" TAACO_MUTEX("12ReaderUnlockEv"));
void RealAwait(absl::Mutex*, const absl::Condition&) __asm__(
    "__real_" TAACO_MUTEX("5AwaitERKNS0_9ConditionE"));
bool RealAwaitWithTimeout(absl::Mutex*, const absl::Condition&,
                          absl::Duration) __asm__(
    "__real_" TAACO_MUTEX("16AwaitWithTimeoutERKNS0_9ConditionENS0_8DurationE"));
void RealNotify(absl::Notification*) __asm__(
    "__real_" TAACO_NOTIFICATION("6NotifyEv"));
void RealWaitForNotification(const absl::Notification*) __asm__(
    "__real_" TAACO_CONST_NOTIFICATION("19WaitForNotificationEv"));
bool RealWaitForNotificationWithTimeout(const absl::Notification*,
                                        absl::Duration) __asm__(
    "__real_" TAACO_CONST_NOTIFICATION(
        "30WaitForNotificationWithTimeoutENS0_8DurationE"));

void WrapLock(absl::Mutex* mutex) __asm__("__wrap_" TAACO_MUTEX("4LockEv"));
void WrapLock(absl::Mutex* mutex) {
  RealLock(mutex);
  __tsan_acquire(mutex);
}
void WrapUnlock(absl::Mutex* mutex) __asm__("__wrap_" TAACO_MUTEX("6UnlockEv"));
void WrapUnlock(absl::Mutex* mutex) {
  __tsan_release(mutex);
  RealUnlock(mutex);
}
void WrapReaderLock(absl::Mutex* mutex) __asm__(
    "__wrap_" TAACO_MUTEX("10ReaderLockEv"));
void WrapReaderLock(absl::Mutex* mutex) {
  RealReaderLock(mutex);
  __tsan_acquire(mutex);
}
void WrapReaderUnlock(absl::Mutex* mutex) __asm__(
    "__wrap_" TAACO_MUTEX("12ReaderUnlockEv"));
void WrapReaderUnlock(absl::Mutex* mutex) {
  __tsan_release(mutex);
  RealReaderUnlock(mutex);
}
// Await unlocks while it waits and locks again before it returns.
void WrapAwait(absl::Mutex* mutex, const absl::Condition& condition) __asm__(
    "__wrap_" TAACO_MUTEX("5AwaitERKNS0_9ConditionE"));
void WrapAwait(absl::Mutex* mutex, const absl::Condition& condition) {
  AnnotatedCondition annotated{mutex, &condition};
  __tsan_release(mutex);
  RealAwait(mutex, absl::Condition(&EvaluateAnnotated, &annotated));
  __tsan_acquire(mutex);
}
bool WrapAwaitWithTimeout(absl::Mutex* mutex, const absl::Condition& condition,
                          absl::Duration timeout) __asm__(
    "__wrap_" TAACO_MUTEX("16AwaitWithTimeoutERKNS0_9ConditionENS0_8DurationE"));
bool WrapAwaitWithTimeout(absl::Mutex* mutex, const absl::Condition& condition,
                          absl::Duration timeout) {
  AnnotatedCondition annotated{mutex, &condition};
  __tsan_release(mutex);
  const bool met = RealAwaitWithTimeout(
      mutex, absl::Condition(&EvaluateAnnotated, &annotated), timeout);
  __tsan_acquire(mutex);
  return met;
}
void WrapNotify(absl::Notification* notification) __asm__(
    "__wrap_" TAACO_NOTIFICATION("6NotifyEv"));
void WrapNotify(absl::Notification* notification) {
  __tsan_release(notification);
  RealNotify(notification);
}
void WrapWaitForNotification(const absl::Notification* notification) __asm__(
    "__wrap_" TAACO_CONST_NOTIFICATION("19WaitForNotificationEv"));
void WrapWaitForNotification(const absl::Notification* notification) {
  RealWaitForNotification(notification);
  __tsan_acquire(const_cast<absl::Notification*>(notification));
}
bool WrapWaitForNotificationWithTimeout(const absl::Notification* notification,
                                        absl::Duration timeout) __asm__(
    "__wrap_" TAACO_CONST_NOTIFICATION(
        "30WaitForNotificationWithTimeoutENS0_8DurationE"));
bool WrapWaitForNotificationWithTimeout(const absl::Notification* notification,
                                        absl::Duration timeout) {
  const bool notified =
      RealWaitForNotificationWithTimeout(notification, timeout);
  if (notified) __tsan_acquire(const_cast<absl::Notification*>(notification));
  return notified;
}

}  // extern "C"
