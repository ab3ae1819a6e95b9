// The snapshot exchange between the engine thread (one writer) and the render thread (one
// reader): three buffers, lock-free. The writer fills its back buffer and publishes it by
// swapping it with the middle one; the reader takes the middle one when it is newer than its
// own. Neither side ever waits for the other: the engine never waits for a frame, the renderer
// never waits for a step, and the renderer always holds a complete snapshot (the writer never
// touches the reader's buffer). Buffers are reused, so a warm exchange allocates nothing.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

namespace hopperapp {

template <class T>
class TripleBuffer {
public:
    /// Writer: the buffer to fill (it still holds what was published two rounds ago, so
    /// vectors keep their capacity).
    T& back() { return buf_[back_]; }
    /// Writer: makes back() the newest snapshot; the writer gets a new back buffer.
    void publish() {
        const std::uint8_t old = middle_.exchange(std::uint8_t(back_ | kFresh), std::memory_order_acq_rel);
        back_ = old & kIndex;
        published_.fetch_add(1, std::memory_order_relaxed);
    }
    /// Reader: takes the newest published snapshot if there is one newer than front().
    /// Returns true when front() changed.
    bool acquire() {
        if (!(middle_.load(std::memory_order_acquire) & kFresh)) return false;
        const std::uint8_t old = middle_.exchange(front_, std::memory_order_acq_rel);
        front_ = old & kIndex;
        return true;
    }
    /// Reader: the snapshot it holds (default-constructed until the first acquire()).
    const T& front() const { return buf_[front_]; }
    /// Whether a snapshot newer than front() waits (reader side; a hint, for skipping frames).
    bool fresh() const { return middle_.load(std::memory_order_acquire) & kFresh; }
    /// Snapshots published so far (statistics).
    std::uint64_t published() const { return published_.load(std::memory_order_relaxed); }

private:
    static constexpr std::uint8_t kIndex = 3, kFresh = 4;
    std::array<T, 3> buf_{};
    std::uint8_t back_ = 0;                 ///< writer's
    std::atomic<std::uint8_t> middle_{1};   ///< index | kFresh when unread
    std::uint8_t front_ = 2;                ///< reader's
    std::atomic<std::uint64_t> published_{0};
};

}  // namespace hopperapp
