// The snapshot exchange under ThreadSanitizer (this program and the engine it runs are built
// with -fsanitize=thread): the real engine thread steps ci-small and publishes while a render
// thread takes snapshots and posts commands. No data race may be reported (TSan fails the
// run), and every snapshot the reader holds is complete: its arrays agree with each other and
// with the engine's particle count of the same publication, and publications only go forward.
#include "gui/engine_thread.h"
#include "gui/triple_buffer.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

using namespace hopperapp;

namespace {

/// A payload that is complete only if every element carries the same number.
struct Payload {
    std::uint64_t seq = 0;
    std::vector<std::uint64_t> data;
};

}  // namespace

TEST(TripleBufferTsan, ReaderAlwaysSeesCompletePayloads) {
    TripleBuffer<Payload> tb;
    std::atomic<bool> stop{false};
    std::thread writer([&] {
        for (std::uint64_t s = 1; s <= 200000; ++s) {
            Payload& p = tb.back();
            p.seq = s;
            p.data.assign(1 + s % 64, s);
            tb.publish();
        }
        stop = true;
    });
    std::uint64_t last = 0, reads = 0;
    while (!stop || tb.fresh()) {
        if (!tb.acquire()) continue;
        const Payload& p = tb.front();
        ASSERT_GT(p.seq, last);
        ASSERT_EQ(p.data.size(), 1 + p.seq % 64);
        for (auto v : p.data) ASSERT_EQ(v, p.seq);
        last = p.seq;
        ++reads;
    }
    writer.join();
    EXPECT_EQ(last, 200000u);
    EXPECT_GT(reads, 10u);
}

TEST(EngineThreadTsan, EngineAndRenderThreadsTogether) {
    EngineOptions o;
    o.scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    o.threads = 2;  // the engine's worker pool too
    o.speed = 0;
    o.publish_interval = 0;  // publish after every step: the most contention
    auto made = EngineThread::create(o);
    ASSERT_TRUE(std::holds_alternative<std::unique_ptr<EngineThread>>(made)) << std::get<std::string>(made);
    auto e = std::move(std::get<std::unique_ptr<EngineThread>>(made));
    std::atomic<int> published{0};
    e->set_on_publish([&] { published.fetch_add(1, std::memory_order_relaxed); });
    e->start();
    std::uint64_t last = 0;
    std::size_t frames = 0;
    const auto t0 = std::chrono::steady_clock::now();
    int k = 0;
    while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(4)) {
        if (!e->frames().acquire()) {
            std::this_thread::yield();
            continue;
        }
        const EngineFrame& f = e->frames().front();
        ASSERT_GT(f.info.seq, last);
        last = f.info.seq;
        ASSERT_EQ(f.snap.centre.size(), f.info.particles);
        ASSERT_EQ(f.snap.radius.size(), f.snap.centre.size());
        ASSERT_EQ(f.snap.value.size(), f.snap.centre.size());
        ASSERT_EQ(f.snap.series_t.size(), f.snap.series_mass.size());
        ++frames;
        // The render thread's commands, as the GUI sends them.
        if (++k % 50 == 0) {
            Command c;
            c.kind = Command::Kind::set_colour;
            c.field = k % 100 == 0 ? ColourField::force : ColourField::diameter;
            e->post(c);
        }
        if (k % 170 == 0) {
            Command c;
            c.kind = Command::Kind::set_param;
            c.key = "contact.particle_particle.friction";
            c.value = k % 340 == 0 ? "0.5" : "0.6";
            e->post(c);
        }
    }
    e->stop();
    EXPECT_GT(frames, 20u);
    EXPECT_GT(published.load(), 20);
    std::printf("TSan: %zu snapshots read, %d published, %zu commands applied\n", frames, published.load(), e->applied().size());
}
