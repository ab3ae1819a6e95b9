// A fixed pool of worker threads for the engine's parallel loops. Static partitioning into
// size() blocks: block k always gets the same index range for the same size, so results are
// deterministic for a given thread count. Which thread runs a block is not fixed: each thread
// takes the next unclaimed block, so that a thread the operating system has descheduled (an
// oversubscribed machine: other jobs, the GUI's render thread) does not hold up a whole parallel
// loop; the caller then runs the blocks itself. The `tid` a job receives is the block's index.
// Nothing caps the count at the core count of this machine.
#pragma once

#include <atomic>
#include <cstdint>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace hopper {

class ThreadPool {
public:
    explicit ThreadPool(int threads);
    ~ThreadPool();
    ThreadPool(const ThreadPool&) = delete;
    ThreadPool& operator=(const ThreadPool&) = delete;

    int size() const { return n_; }

    /// Runs fn(k) for every block k in [0, size()), each once, in parallel, and returns when all
    /// are done. Any thread may run any block.
    void run(const std::function<void(int)>& fn);

    /// Splits [0, n) into size() contiguous blocks; fn(begin, end, tid).
    template <class F>
    void parallel_for(std::size_t n, F&& fn) {
        if (serial(n)) { fn(std::size_t(0), n, 0); return; }
        run([&](int tid) {
            const auto [b, e] = block(n, tid);
            fn(b, e, tid);
        });
    }

    /// True where parallel_for(n) runs in one block on the calling thread.
    bool serial(std::size_t n) const { return n_ == 1 || n < 64; }

    std::pair<std::size_t, std::size_t> block(std::size_t n, int tid) const {
        const std::size_t chunk = (n + n_ - 1) / n_;
        const std::size_t b = std::min(n, chunk * std::size_t(tid));
        const std::size_t e = std::min(n, b + chunk);
        return {b, e};
    }

private:
    void worker(int thread);
    /// Runs the current job's unclaimed blocks of generation `gen` until none is left.
    void take_blocks(std::uint32_t gen);
    int n_;
    std::vector<std::thread> threads_;
    // Workers spin briefly on generation_ before they sleep on start_cv_: a step has several
    // parallel loops back to back, and a wake-up through the kernel costs tens of microseconds.
    std::mutex m_;
    std::condition_variable start_cv_, done_cv_;
    const std::function<void(int)>* job_ = nullptr;
    std::atomic<std::size_t> generation_{0};
    /// The job's generation (high 32 bits) and its next unclaimed block (low 32 bits): one
    /// word, so that a thread late from an earlier job can never claim a block of the next.
    std::atomic<std::uint64_t> claim_{0};
    std::atomic<int> pending_{0};  ///< blocks of the current job not finished yet
    std::atomic<int> sleepers_{0};
    std::atomic<bool> stop_{false};
};

/// pool->parallel_for(n, fn), or fn(0, n, 0) on the calling thread where pool is null.
template <class F>
void parallel_for(ThreadPool* pool, std::size_t n, F&& fn) {
    if (pool) pool->parallel_for(n, fn);
    else fn(std::size_t(0), n, 0);
}

/// How many blocks (tids) parallel_for(pool, n, fn) hands out: per-block results sized by it.
inline int blocks(const ThreadPool* pool, std::size_t n) { return pool && !pool->serial(n) ? pool->size() : 1; }

}  // namespace hopper
