#include "hopper/thread_pool.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define HOPPER_PAUSE() _mm_pause()
#else
#define HOPPER_PAUSE() std::this_thread::yield()
#endif

namespace hopper {

namespace {
// Waiting: pause iterations first (the next loop of a step usually starts within tens of
// microseconds; 2,000 pauses are about 40 us here: bench.toml 1.5 % faster with two threads than
// with 200, whose waits went on in sched_yield, a system call, and a VM's interrupt handling),
// then yields (so that an oversubscribed machine, e.g. two test programs on two cores, gives the
// core to whoever has work), then sleep on the condition variable.
constexpr int kPause = 2000;
constexpr int kSpin = 4000;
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

void ThreadPool::take_blocks(std::uint32_t gen) {
    for (;;) {
        std::uint64_t s = claim_.load(std::memory_order_acquire);
        for (;;) {
            if (std::uint32_t(s >> 32) != gen || int(s & 0xffffffffu) >= n_) return;
            if (claim_.compare_exchange_weak(s, s + 1, std::memory_order_acq_rel)) break;
        }
        (*job_)(int(s & 0xffffffffu));
        if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
            std::lock_guard<std::mutex> lk(m_);
            done_cv_.notify_one();
        }
    }
}

void ThreadPool::run(const std::function<void(int)>& fn) {
    if (n_ == 1) { fn(0); return; }
    job_ = &fn;  // published by the store of claim_ below
    pending_.store(n_);
    const std::uint32_t gen = std::uint32_t(generation_.load() + 1);
    claim_.store(std::uint64_t(gen) << 32, std::memory_order_release);
    generation_.fetch_add(1);
    if (sleepers_.load() > 0) {
        { std::lock_guard<std::mutex> lk(m_); }
        start_cv_.notify_all();
    }
    take_blocks(gen);  // the caller works too, and takes over the blocks of a late thread
    for (int k = 0; k < kSpin && pending_.load(std::memory_order_acquire) != 0; ++k) backoff(k);
    if (pending_.load(std::memory_order_acquire) != 0) {
        std::unique_lock<std::mutex> lk(m_);
        done_cv_.wait(lk, [this] { return pending_.load() == 0; });
    }
}

void ThreadPool::worker(int) {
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
        take_blocks(std::uint32_t(seen));
    }
}

}  // namespace hopper
