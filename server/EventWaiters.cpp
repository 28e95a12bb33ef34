#include "server/EventWaiters.h"

#include <algorithm>

namespace nbflip::server {

void EventWaiters::publish(const std::vector<std::pair<std::string, std::int64_t>>& events) {
  if (events.empty()) return;
  {
    const std::lock_guard lock(mutex_);
    for (const auto& [id, seq] : events) {
      std::int64_t& last = lastSeq_[id];
      last = std::max(last, seq);
    }
  }
  cv_.notify_all();
}

bool EventWaiters::wait(const std::string& id, std::int64_t after,
                        std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  const std::uint64_t generation = generation_;
  return cv_.wait_for(lock, timeout, [&] {
    if (woken_ || generation_ != generation) return true;
    const auto it = lastSeq_.find(id);
    return it != lastSeq_.end() && it->second > after;
  });
}

void EventWaiters::wakeEveryoneOnce() {
  {
    const std::lock_guard lock(mutex_);
    ++generation_;
  }
  cv_.notify_all();
}

std::uint64_t EventWaiters::generation() {
  const std::lock_guard lock(mutex_);
  return generation_;
}

void EventWaiters::wakeAll() {
  {
    const std::lock_guard lock(mutex_);
    woken_ = true;
  }
  cv_.notify_all();
}

}  // namespace nbflip::server
