// BoundedBatchWriter: pushes never wait for the writer, a full queue
// refuses items (so that memory stays bounded however fast producers are),
// batches arrive in order, Flush waits for what was pushed before it,
// destruction writes what is queued, and written items come back to the
// producers as spares (their buffers reused), never more than the option.
#include "common/util/bounded_batch_writer.h"

#include <string>
#include <vector>

#include "absl/synchronization/notification.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

TEST(BoundedBatchWriterTest, AFullQueueRefusesWhileTheWriterIsStuck) {
  absl::Notification release;
  absl::Mutex mutex;
  std::vector<int> written;
  {
    BoundedBatchWriter<int> writer(
        {.capacity = 10, .max_batch = 4}, [&](std::vector<int>& batch) {
          release.WaitForNotification();
          absl::MutexLock lock(&mutex);
          written.insert(written.end(), batch.begin(), batch.end());
        });
    int accepted = 0;
    for (int i = 0; i < 1000; ++i) {
      int item = i;
      if (writer.TryPush(item)) ++accepted;
    }
    // The queue holds 10; the stuck writer took at most one batch of 4.
    EXPECT_GE(accepted, 10);
    EXPECT_LE(accepted, 14);
    EXPECT_LE(writer.queued(), 10u);
    release.Notify();
    writer.Flush();
    absl::MutexLock lock(&mutex);
    EXPECT_EQ(static_cast<int>(written.size()), accepted);
    for (size_t i = 1; i < written.size(); ++i) {
      EXPECT_LT(written[i - 1], written[i]);  // in push order
    }
  }
}

TEST(BoundedBatchWriterTest, BatchesAreBoundedAndDestructionDrains) {
  std::vector<size_t> batch_sizes;
  int total = 0;
  {
    BoundedBatchWriter<std::string> writer(
        {.capacity = 100000, .max_batch = 64},
        [&](std::vector<std::string>& batch) {
          batch_sizes.push_back(batch.size());
          total += static_cast<int>(batch.size());
        });
    for (int i = 0; i < 5000; ++i) {
      std::string item = std::to_string(i);
      ASSERT_TRUE(writer.TryPush(item));
    }
  }
  EXPECT_EQ(total, 5000);
  for (size_t size : batch_sizes) EXPECT_LE(size, 64u);
}

TEST(BoundedBatchWriterTest, WrittenItemsComeBackAsSparesWithTheirBuffers) {
  absl::Mutex mutex;
  // Paused while the five are pushed: no write completes, so no spare exists
  // that a push could take back before all five are queued.
  bool paused = true;
  BoundedBatchWriter<std::string> writer(
      {.capacity = 100, .max_batch = 100, .spares = 3},
      [&](std::vector<std::string>&) {
        absl::MutexLock lock(&mutex);
        mutex.Await(absl::Condition(
            +[](bool* p) { return !*p; }, &paused));
      });
  for (int i = 0; i < 5; ++i) {
    std::string item(1000, static_cast<char>('a' + i));
    ASSERT_TRUE(writer.TryPush(item));
    EXPECT_TRUE(item.empty());
  }
  {
    absl::MutexLock lock(&mutex);
    paused = false;
  }
  writer.Flush();
  {
    absl::MutexLock lock(&mutex);
    paused = true;  // no more spares come back meanwhile
  }
  // Three of the five written (the option's bound) come back, as written,
  // for their callers to refill; then there are none.
  std::vector<size_t> capacities;
  for (int i = 0; i < 5; ++i) {
    std::string item = "x";
    ASSERT_TRUE(writer.TryPush(item));
    capacities.push_back(item.capacity());
    if (i < 3) {
      EXPECT_EQ(item.size(), 1000u);
    }
  }
  for (int i = 0; i < 5; ++i) {
    if (i < 3) {
      EXPECT_GE(capacities[i], 1000u);
    } else {
      EXPECT_LT(capacities[i], 1000u);
    }
  }
  absl::MutexLock lock(&mutex);
  paused = false;
}

}  // namespace
}  // namespace taaco
