// Hands snapshots from the simulation thread to a render thread: a fixed pool of buffers
// (no allocation once warm), a bounded queue (the simulation waits only when the renderer is
// `capacity` frames behind), and a stop flag either side can raise.
#pragma once

#include "render/snapshot.h"

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>

namespace hopperapp {

class SnapshotQueue {
public:
    explicit SnapshotQueue(std::size_t capacity = 2) {
        for (std::size_t i = 0; i < capacity + 1; ++i) free_.push_back(std::make_unique<Snapshot>());
    }

    /// A buffer to fill (waits for one); null once stopped.
    std::unique_ptr<Snapshot> acquire() {
        std::unique_lock lk(m_);
        cv_.wait(lk, [&] { return stopped_ || !free_.empty(); });
        if (stopped_) return nullptr;
        auto s = std::move(free_.front());
        free_.pop_front();
        return s;
    }
    /// Queues a filled buffer for the renderer.
    void push(std::unique_ptr<Snapshot> s) {
        {
            std::lock_guard lk(m_);
            full_.push_back(std::move(s));
        }
        cv_.notify_all();
    }
    /// The next filled buffer (waits); null when closed and drained, or stopped.
    std::unique_ptr<Snapshot> pop() {
        std::unique_lock lk(m_);
        cv_.wait(lk, [&] { return stopped_ || closed_ || !full_.empty(); });
        if (stopped_ || full_.empty()) return nullptr;
        auto s = std::move(full_.front());
        full_.pop_front();
        return s;
    }
    /// Gives a drawn buffer back.
    void release(std::unique_ptr<Snapshot> s) {
        {
            std::lock_guard lk(m_);
            free_.push_back(std::move(s));
        }
        cv_.notify_all();
    }
    /// No more snapshots will come: pop() drains what is queued, then returns null.
    void close() {
        {
            std::lock_guard lk(m_);
            closed_ = true;
        }
        cv_.notify_all();
    }
    /// Abandon everything (an error on either side).
    void stop() {
        {
            std::lock_guard lk(m_);
            stopped_ = true;
        }
        cv_.notify_all();
    }
    bool stopped() const {
        std::lock_guard lk(m_);
        return stopped_;
    }

private:
    mutable std::mutex m_;
    std::condition_variable cv_;
    std::deque<std::unique_ptr<Snapshot>> free_, full_;
    bool closed_ = false, stopped_ = false;
};

}  // namespace hopperapp
