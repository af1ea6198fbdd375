#ifndef TAACO_COMMON_SERVER_ARENA_MESSAGE_ALLOCATOR_H_
#define TAACO_COMMON_SERVER_ARENA_MESSAGE_ALLOCATOR_H_

#include <memory>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "google/protobuf/arena.h"
#include "grpcpp/support/message_allocator.h"

namespace taaco {

// Request and response of a callback-API method on a protobuf arena that is
// reused from call to call. A Predict request holds dozens of short strings
// (task items, state variable names) and its response a few more; parsed
// into heap messages, each is a malloc and a free. On a reused arena they
// are pointer bumps in a block the holder keeps, and the call's end frees
// them all at once.
template <typename Request, typename Response>
class ArenaMessageAllocator : public grpc::MessageAllocator<Request, Response> {
 public:
  // Holders (each with a first arena block of `block_bytes`) kept for reuse
  // at most; more calls in flight than that allocate and free their own.
  explicit ArenaMessageAllocator(size_t max_pooled = 64,
                                 size_t block_bytes = 16 << 10)
      : max_pooled_(max_pooled), block_bytes_(block_bytes) {}

  ~ArenaMessageAllocator() override {
    absl::MutexLock lock(&mutex_);
    for (Holder* holder : pool_) delete holder;
  }

  grpc::MessageHolder<Request, Response>* AllocateMessages() override {
    Holder* holder = nullptr;
    {
      absl::MutexLock lock(&mutex_);
      if (!pool_.empty()) {
        holder = pool_.back();
        pool_.pop_back();
      }
    }
    if (holder == nullptr) holder = new Holder(this, block_bytes_);
    holder->CreateMessages();
    return holder;
  }

 private:
  class Holder : public grpc::MessageHolder<Request, Response> {
   public:
    Holder(ArenaMessageAllocator* owner, size_t block_bytes)
        : owner_(owner),
          block_(new char[block_bytes]),
          arena_(Options(block_.get(), block_bytes)) {}

    void CreateMessages() {
      this->set_request(
          google::protobuf::Arena::CreateMessage<Request>(&arena_));
      this->set_response(
          google::protobuf::Arena::CreateMessage<Response>(&arena_));
    }

    // The call is over: its messages go with the arena's contents (the first
    // block stays), and the holder goes back to the pool.
    void Release() override {
      arena_.Reset();
      owner_->Return(this);
    }

   private:
    static google::protobuf::ArenaOptions Options(char* block, size_t size) {
      google::protobuf::ArenaOptions options;
      options.initial_block = block;
      options.initial_block_size = size;
      return options;
    }

    ArenaMessageAllocator* owner_;
    std::unique_ptr<char[]> block_;  // outlives arena_ (declared first)
    google::protobuf::Arena arena_;
  };

  void Return(Holder* holder) {
    {
      absl::MutexLock lock(&mutex_);
      if (pool_.size() < max_pooled_) {
        pool_.push_back(holder);
        return;
      }
    }
    delete holder;
  }

  const size_t max_pooled_;
  const size_t block_bytes_;
  absl::Mutex mutex_;
  std::vector<Holder*> pool_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_ARENA_MESSAGE_ALLOCATOR_H_
