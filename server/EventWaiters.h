#pragma once
// The event streams' waiting room, shared by the job stores: a stream waits for "job X has an
// event after seq N", and a committed write (or, for a shared store, a notification from
// another node) says "job X now has events up to seq M". Only the streams of that job wake.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace nbflip::server {

class EventWaiters {
 public:
  /// Job `id` has events up to `seq` (std::numeric_limits max: it was deleted).
  void publish(const std::vector<std::pair<std::string, std::int64_t>>& events);
  /// See JobStore::waitForEvent.
  bool wait(const std::string& id, std::int64_t after, std::chrono::milliseconds timeout);
  /// Every current waiter returns true once (a shared store's notifications may have been
  /// missed, e.g. while its listening connection was down: each stream reads the log again).
  void wakeEveryoneOnce();
  /// How many times wakeEveryoneOnce was called (for waiters that poll with a zero timeout).
  std::uint64_t generation();
  /// Every waiter, now and later, returns at once (shutdown).
  void wakeAll();

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<std::string, std::int64_t> lastSeq_;  ///< under mutex_
  std::uint64_t generation_ = 0;                 ///< under mutex_
  bool woken_ = false;                           ///< under mutex_
};

}  // namespace nbflip::server
