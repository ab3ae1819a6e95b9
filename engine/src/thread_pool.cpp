#include "hopper/thread_pool.h"

namespace hopper {

ThreadPool::ThreadPool(int threads) : n_(threads < 1 ? 1 : threads) {
    for (int t = 1; t < n_; ++t) threads_.emplace_back([this, t] { worker(t); });
}

ThreadPool::~ThreadPool() {
    {
        std::lock_guard<std::mutex> lk(m_);
        stop_ = true;
        ++generation_;
    }
    start_cv_.notify_all();
    for (auto& th : threads_) th.join();
}

void ThreadPool::run(const std::function<void(int)>& fn) {
    if (n_ == 1) { fn(0); return; }
    {
        std::lock_guard<std::mutex> lk(m_);
        job_ = &fn;
        pending_ = n_ - 1;
        ++generation_;
    }
    start_cv_.notify_all();
    fn(0);
    std::unique_lock<std::mutex> lk(m_);
    done_cv_.wait(lk, [this] { return pending_ == 0; });
    job_ = nullptr;
}

void ThreadPool::worker(int tid) {
    std::size_t seen = 0;
    for (;;) {
        const std::function<void(int)>* job;
        {
            std::unique_lock<std::mutex> lk(m_);
            start_cv_.wait(lk, [&] { return generation_ != seen; });
            seen = generation_;
            if (stop_) return;
            job = job_;
        }
        (*job)(tid);
        {
            std::lock_guard<std::mutex> lk(m_);
            if (--pending_ == 0) done_cv_.notify_one();
        }
    }
}

}  // namespace hopper
