#include "hopper/thread_pool.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define HOPPER_PAUSE() _mm_pause()
#else
#define HOPPER_PAUSE() std::this_thread::yield()
#endif

namespace hopper {

namespace {
// Waiting: a few pause iterations (the next loop of a step usually starts within microseconds),
// then yields (so that an oversubscribed machine, e.g. two test programs on two cores, gives the
// core to whoever has work), then sleep on the condition variable.
constexpr int kPause = 200;
constexpr int kSpin = 2000;
inline void backoff(int k) {
    if (k < kPause) HOPPER_PAUSE();
    else std::this_thread::yield();
}
}  // namespace

ThreadPool::ThreadPool(int threads) : n_(threads < 1 ? 1 : threads) {
    for (int t = 1; t < n_; ++t) threads_.emplace_back([this, t] { worker(t); });
}

ThreadPool::~ThreadPool() {
    stop_.store(true);
    generation_.fetch_add(1);
    {
        std::lock_guard<std::mutex> lk(m_);
    }
    start_cv_.notify_all();
    for (auto& th : threads_) th.join();
}

void ThreadPool::run(const std::function<void(int)>& fn) {
    if (n_ == 1) { fn(0); return; }
    job_ = &fn;  // published by the increment of generation_ below
    pending_.store(n_ - 1);
    generation_.fetch_add(1);
    if (sleepers_.load() > 0) {
        { std::lock_guard<std::mutex> lk(m_); }
        start_cv_.notify_all();
    }
    fn(0);
    for (int k = 0; k < kSpin && pending_.load(std::memory_order_acquire) != 0; ++k) backoff(k);
    if (pending_.load(std::memory_order_acquire) != 0) {
        std::unique_lock<std::mutex> lk(m_);
        done_cv_.wait(lk, [this] { return pending_.load() == 0; });
    }
}

void ThreadPool::worker(int tid) {
    std::size_t seen = 0;
    for (;;) {
        int k = 0;
        while (generation_.load(std::memory_order_acquire) == seen && k < kSpin) { backoff(k); ++k; }
        if (generation_.load() == seen) {
            std::unique_lock<std::mutex> lk(m_);
            sleepers_.fetch_add(1);
            start_cv_.wait(lk, [&] { return generation_.load() != seen; });
            sleepers_.fetch_sub(1);
        }
        seen = generation_.load();
        if (stop_.load()) return;
        (*job_)(tid);
        if (pending_.fetch_sub(1) == 1) {
            std::lock_guard<std::mutex> lk(m_);
            done_cv_.notify_one();
        }
    }
}

}  // namespace hopper
