// Neighbour search against an all-pairs reference, for polydisperse sets with a size ratio of
// 10 (and 20), with and without periodic axes, with 1 and 3 threads.
#include "fixture.h"

#include "hopper/neighbor.h"
#include "neighbor_reference.h"

#include <algorithm>
#include <array>
#include <numeric>
#include <random>
#include <set>

using namespace hoptest;

namespace {

hopper::Particles random_set(std::size_t n, double rmin, double rmax, const Vec3& box, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    hopper::Particles p;
    for (std::size_t i = 0; i < n; ++i) {
        // Log-uniform radii: many small, some large (overlaps allowed: this tests the search).
        const double r = rmin * std::pow(rmax / rmin, u(rng));
        p.add(Vec3(u(rng) * box.x(), u(rng) * box.y(), u(rng) * box.z()), Vec3::Zero(), Vec3::Zero(), 2 * r,
              2500, 0, std::uint32_t(i));
    }
    return p;
}

std::set<std::pair<hopper::Index, hopper::Index>> list_pairs(const hopper::PairList& l) {
    std::set<std::pair<hopper::Index, hopper::Index>> s;
    for (std::size_t i = 0; i + 1 < l.offset.size(); ++i)
        for (auto k = l.offset[i]; k < l.offset[i + 1]; ++k) {
            const auto j = l.j[k];
            EXPECT_TRUE(s.emplace(std::min<hopper::Index>(i, j), std::max<hopper::Index>(i, j)).second)
                << "pair found twice: " << i << " " << j;
        }
    return s;
}

void compare(const hopper::Particles& p, const hopper::Domain& dom, double skin, int threads) {
    hopper::ThreadPool pool(threads);
    hopper::PairList list;
    hopper::build_pair_list(p, dom, skin, pool, list);
    const auto got = list_pairs(list);
    const auto ref = hopper::all_pairs(p, dom, skin);
    const std::set<std::pair<hopper::Index, hopper::Index>> want(ref.begin(), ref.end());
    EXPECT_EQ(got.size(), want.size());
    EXPECT_TRUE(got == want);
    EXPECT_GT(want.size(), p.size() / 4) << "the test set should be dense enough to have pairs";
}

}  // namespace

TEST(Neighbor, MatchesAllPairsSizeRatio10) {
    for (unsigned seed : {1u, 2u, 3u}) {
        auto p = random_set(3000, 0.0005, 0.005, Vec3(0.1, 0.1, 0.1), seed);
        hopper::Domain dom;
        compare(p, dom, 0.0002, 1);
        compare(p, dom, 0.0002, 3);
    }
}

TEST(Neighbor, MatchesAllPairsSizeRatio20Periodic) {
    auto p = random_set(3000, 0.00025, 0.005, Vec3(0.1, 0.1, 0.1), 7);
    hopper::Domain dom;
    dom.lo = Vec3::Zero();
    dom.hi = Vec3(0.1, 0.1, 0.1);
    dom.periodic = {true, false, true};
    compare(p, dom, 0.0003, 2);
}

TEST(Neighbor, PeriodicBoxTooShortIsRefused) {
    auto p = random_set(100, 0.004, 0.005, Vec3(0.02, 0.02, 0.02), 3);
    hopper::Domain dom;
    dom.lo = Vec3::Zero();
    dom.hi = Vec3(0.02, 0.02, 0.02);
    dom.periodic = {true, true, true};
    hopper::ThreadPool pool(1);
    hopper::PairList list;
    EXPECT_THROW(hopper::build_pair_list(p, dom, 0.001, pool, list), std::runtime_error);
}

// History survives rebuilds: a sphere sliding on another keeps its tangential spring when the
// lists are rebuilt every step and when an unrelated particle is removed (the indices shift):
// the run matches, bit for bit, one that never rebuilds.
TEST(Neighbor, HistorySurvivesRebuildAndRemoval) {
    const auto glass = material(1e8, 0.25, 2460);
    auto model = bare_model(glass, 1e-6);
    model.particle_particle = {0.5, 0.6, 0.0};
    hopper::Particles p;
    p.add(Vec3(0, 0, 0), Vec3::Zero(), Vec3::Zero(), 0.005, glass.density, 0, 0);
    p.add(Vec3(1.0, 0, 0), Vec3::Zero(), Vec3::Zero(), 0.005, glass.density, 0, 1);  // far away
    p.add(Vec3(0, 0, 0.00499), Vec3(0.01, 0, -0.02), Vec3::Zero(), 0.005, glass.density, 0, 2);
    hopper::Simulation a(model, p), b(model, p);
    auto spring = [](const hopper::Simulation& sim) {
        const auto& l = sim.pair_list();
        for (std::size_t i = 0; i + 1 < l.offset.size(); ++i)
            for (auto k = l.offset[i]; k < l.offset[i + 1]; ++k)
                if (l.hist[k].norm() > 0) return l.hist[k];
        return Vec3(Vec3::Zero());
    };
    for (int s = 0; s < 100; ++s) {
        if (s == 30) b.remove_particles({1, 0, 1});
        b.invalidate_lists();
        a.step();
        b.step();
    }
    EXPECT_EQ(b.particles().size(), 2u);
    EXPECT_GT(spring(a).norm(), 0);
    EXPECT_EQ(spring(a), spring(b));
    EXPECT_EQ(a.particles().x[2], b.particles().x[1]);
    EXPECT_EQ(a.particles().w[2], b.particles().w[1]);
}

// remove_particles compacts the lists in place (no rebuild) when they are valid. The survivors'
// touching pairs are the same, in the same order, as after a rebuild, so the trajectories must be
// bitwise equal to those of a run that rebuilds at the removal (one thread, fewer particles than
// the spatial re-sort threshold, so that a rebuild keeps the particle order).
TEST(Neighbor, RemovalCompactsTheListsExactlyLikeARebuild) {
    const auto glass = material(1e8, 0.25, 2460);
    auto model = bare_model(glass, 1e-6);
    model.particle_particle = {0.5, 0.6, 0.01};
    model.gravity = Vec3(0, 0, -9.81);
    hopper::Particles p;
    std::uint64_t id = 0;
    for (int x = 0; x < 5; ++x)
        for (int y = 0; y < 5; ++y)
            for (int z = 0; z < 5; ++z) {
                const double s = 0.00498;  // 0.02 mm overlaps: every neighbour touches
                const Vec3 v(0.02 * std::sin(1.3 * double(id)), 0.02 * std::cos(0.7 * double(id)), 0.01 * std::sin(2.1 * double(id)));
                p.add(Vec3(x * s, y * s, z * s), v, Vec3::Zero(), 0.005, glass.density, 0, id++);
            }
    hopper::Simulation a(model, p), b(model, p);
    std::size_t removed = 0, contacts = 0;
    for (int s = 0; s < 120; ++s) {
        if (s == 60) contacts = a.contacts();
        if (s == 20 || s == 21 || s == 50) {
            std::vector<char> keep(a.particles().size(), 1);
            for (std::size_t i = 0; i < keep.size(); i += 7) keep[i] = 0;
            for (char k : keep) removed += k ? 0 : 1;
            a.remove_particles(keep);  // lists valid: compacted
            b.invalidate_lists();
            b.remove_particles(keep);  // lists invalid: rebuilt
        }
        ASSERT_EQ(a.step(), hopper::StepStatus::ok);
        ASSERT_EQ(b.step(), hopper::StepStatus::ok);
    }
    EXPECT_EQ(a.particles().size(), 125u - removed);
    EXPECT_GT(contacts, 100u);  // the removals happened inside a touching packing
    EXPECT_LT(a.profile().rebuilds, b.profile().rebuilds);
    EXPECT_EQ(a.state_hash(), b.state_hash());
}

// grid_order: the stable sort by the neighbour grid's cell key (major axis: the longest extent,
// run axis: the shortest), and particles in that order make the search see them in cell order.
TEST(Neighbor, GridOrderIsTheStableCellOrder) {
    for (double spread : {0.05, 50.0}) {
        hopper::Particles p;
        std::uint64_t s = 12345;
        auto u = [&] { s = s * 6364136223846793005ull + 1442695040888963407ull; return double(s >> 11) / 9007199254740992.0; };
        for (int i = 0; i < 3000; ++i)
            p.add(Vec3(spread * u(), spread * u(), 0.05 * u()), Vec3::Zero(), Vec3::Zero(), 0.005, 2460, 0, std::uint64_t(i));
        hopper::Domain dom;
        const double skin = 0.0005;
        hopper::ThreadPool pool(1);
        hopper::PairList list;
        const auto stats = hopper::build_pair_list(p, dom, skin, pool, list);
        EXPECT_EQ(stats.in_cell_order, false) << "random order";
        const double cell = stats.cell_size;
        const auto order = hopper::grid_order(p, dom, skin);
        Vec3 lo = p.x[0], hi = p.x[0];
        for (const auto& x : p.x) { lo = lo.cwiseMin(x); hi = hi.cwiseMax(x); }
        std::array<int, 3> ax{0, 1, 2};
        const Vec3 ext = hi - lo;
        std::stable_sort(ax.begin(), ax.end(), [&](int a, int b) { return ext[a] < ext[b]; });
        EXPECT_EQ(hopper::grid_axes(p), ax);
        if (spread > 1) { EXPECT_EQ(ax[0], 2) << "the thin axis (z) is the run axis"; }
        auto key = [&](hopper::Index i) {
            const Vec3 c = (p.x[i] - lo) / cell;
            return std::array<std::uint64_t, 3>{std::uint64_t(c[ax[2]]), std::uint64_t(c[ax[1]]), std::uint64_t(c[ax[0]])};
        };
        std::vector<hopper::Index> ref(p.size());
        std::iota(ref.begin(), ref.end(), hopper::Index(0));
        std::stable_sort(ref.begin(), ref.end(), [&](hopper::Index a, hopper::Index b) { return key(a) < key(b); });
        EXPECT_EQ(order, ref) << "spread " << spread;
        // The grid's bounds and cells found by two threads (per block, joined): the same order.
        hopper::ThreadPool two(2);
        EXPECT_EQ(hopper::grid_order(p, dom, skin, nullptr, &two), ref) << "spread " << spread;
        // In that order: the same pairs, found as contiguous ranges.
        hopper::Particles q = p;
        q.permute(order);
        hopper::PairList sorted;
        EXPECT_TRUE(hopper::build_pair_list(q, dom, skin, pool, sorted).in_cell_order) << "spread " << spread;
        std::set<std::pair<hopper::Index, hopper::Index>> a, b;
        for (hopper::Index i = 0; i < p.size(); ++i)
            for (auto k = list.offset[i]; k < list.offset[i + 1]; ++k) a.insert(std::minmax(p.id[i], p.id[list.j[k]]));
        for (hopper::Index i = 0; i < q.size(); ++i)
            for (auto k = sorted.offset[i]; k < sorted.offset[i + 1]; ++k) b.insert(std::minmax(q.id[i], q.id[sorted.j[k]]));
        EXPECT_EQ(a, b) << "spread " << spread;
        if (spread < 1) { EXPECT_GT(a.size(), 1000u); }
    }
}

// The major axis of the cell order is the longest extent of the particles (a block of the
// order then meets the next block across the smallest section), the run axis the shortest.
TEST(Neighbor, GridAxesFollowTheExtents) {
    auto line = [](const Vec3& step) {
        hopper::Particles p;
        for (int i = 0; i < 10; ++i) p.add(double(i) * step, Vec3::Zero(), Vec3::Zero(), 0.005, 2460, 0, std::uint32_t(i));
        p.add(Vec3(0.001, 0.002, 0.003), Vec3::Zero(), Vec3::Zero(), 0.005, 2460, 0, 10);
        return p;
    };
    EXPECT_EQ(hopper::grid_axes(line(Vec3(0.01, 0.002, 0.001))), (std::array<int, 3>{2, 1, 0}));  // long along x
    EXPECT_EQ(hopper::grid_axes(line(Vec3(0.001, 0.002, 0.01))), (std::array<int, 3>{0, 1, 2}));  // a column
    EXPECT_EQ(hopper::grid_axes(line(Vec3(0.002, 0.01, 0.001))), (std::array<int, 3>{2, 0, 1}));
    EXPECT_EQ(hopper::grid_axes(hopper::Particles{}), (std::array<int, 3>{0, 1, 2}));
}

// The adaptive skin (each particle its own share, from its speed at the build) must keep every
// touching pair on the list between rebuilds: particles rain into a box, settle and rattle;
// every 10th step each touching pair (all-pairs search with no skin) and each particle touching a
// wall must be listed. Fails if a share were not honoured by the trigger, by the search reach or
// by the owner rule.
// With the local list updates (the default: the pairs a few movers gain join the loose pairs,
// their walls their wall rows) and without (the whole bed rebuilt every time).
void lists_every_contact(std::size_t local_max) {
    const auto glass = material(1e8, 0.25, 2460);
    auto model = bare_model(glass, 2e-5);
    ASSERT_GT(model.skin_steps, 0) << "the adaptive skin is the default";
    model.local_update_max = local_max;
    const auto p = raining_box(model, 5);
    hopper::Simulation sim(model, p);
    std::size_t checked = 0, touching = 0;
    double smin = 1, smax = 0;
    for (int s = 1; s <= 15000; ++s) {
        ASSERT_EQ(sim.step(), hopper::StepStatus::ok) << sim.report().cause;
        if (s % 10) continue;
        auto got = list_pairs(sim.pair_list());
        const auto& lp = sim.loose_pairs();
        for (std::size_t q = 0; q < lp.size(); ++q) {
            ASSERT_TRUE(q == 0 || std::make_pair(lp.owner[q - 1], lp.j[q - 1]) < std::make_pair(lp.owner[q], lp.j[q]))
                << "the loose pairs are sorted by owner, then partner, each once";
            ASSERT_TRUE(got.emplace(std::min(lp.owner[q], lp.j[q]), std::max(lp.owner[q], lp.j[q])).second)
                << "loose pair " << lp.owner[q] << " " << lp.j[q] << " is also in the rows";
        }
        for (const auto& pr : hopper::all_pairs(sim.particles(), model.domain, 0.0)) {
            ASSERT_TRUE(got.count(pr)) << "step " << s << ": touching pair " << pr.first << " " << pr.second << " is not listed";
            ++touching;
        }
        const auto& P = sim.particles();
        const auto& wl = sim.wall_list();
        for (std::size_t i = 0; i < P.size(); ++i)
            for (std::size_t w = 0; w < model.walls.size(); ++w) {
                if (model.walls[w].closest(P.x[i]).dist2 >= P.radius[i] * P.radius[i]) continue;
                bool listed = false;
                for (auto k = wl.offset[i]; k < wl.offset[i + 1]; ++k) listed |= wl.wall[k] == w;
                ASSERT_TRUE(listed) << "step " << s << ": particle " << i << " touches wall " << w << " unlisted";
                ++touching;
            }
        for (double sh : sim.skin_shares()) { smin = std::min(smin, sh); smax = std::max(smax, sh); }
        ++checked;
    }
    std::printf("[measured] adaptive skin (local updates up to %zu movers): %zu checks, %zu touching pairs, all listed; shares %.3g "
                "to %.3g m, %zu rebuilds, %zu local updates (%zu movers)\n",
                local_max, checked, touching, smin, smax, sim.profile().rebuilds, sim.profile().local_updates, sim.profile().movers);
    EXPECT_GT(touching, 100 * checked) << "the bed should be dense";
    EXPECT_LT(smin, smax) << "the shares should differ with the speeds";
    if (local_max > 0) EXPECT_GT(sim.profile().local_updates, 100u) << "the test should exercise the local updates";
    else EXPECT_EQ(sim.profile().local_updates, 0u);
}

TEST(Neighbor, AdaptiveSkinListsEveryContact) {
    lists_every_contact(hopper::Model{}.local_update_max);
    lists_every_contact(0);
}

// A checkpoint resumed under the other kind of skin rebuilds its lists first: lists built with
// thin shares must not be kept under a fixed skin's trigger of skin/2 (a particle could then move
// into an unlisted contact), nor fixed-skin lists under the shares. The same kind resumes without
// a rebuild (the next step is the saved run's).
TEST(Neighbor, CheckpointUnderTheOtherSkinRebuilds) {
    const auto glass = material(1e8, 0.25, 2460);
    for (double saved : {40.0, 0.0})
        for (double resumed : {40.0, 0.0}) {
            auto model = bare_model(glass, 2e-5);
            auto p = raining_box(model, 7);
            model.skin_steps = saved;
            hopper::Simulation a(model, p);
            for (int s = 0; s < 200; ++s) ASSERT_EQ(a.step(), hopper::StepStatus::ok);
            hopper::Archive ar;
            a.save(ar);
            model.skin_steps = resumed;
            hopper::Simulation b(model, p);
            ASSERT_EQ(b.load(ar), "");
            const std::size_t before = b.profile().rebuilds;
            // The first step after the load rebuilds when the kind changed, or when the saved
            // run rebuilds at that step anyway.
            const std::size_t a_before = a.profile().rebuilds;
            ASSERT_EQ(a.step(), hopper::StepStatus::ok);
            ASSERT_EQ(b.step(), hopper::StepStatus::ok);
            const bool due = a.profile().rebuilds > a_before;
            const bool rebuilt = b.profile().rebuilds > before;
            EXPECT_EQ(rebuilt, due || (saved > 0) != (resumed > 0)) << "saved skin_steps " << saved << ", resumed " << resumed;
            if ((saved > 0) == (resumed > 0)) { EXPECT_EQ(a.state_hash(), b.state_hash()) << "the same kind resumes bit for bit"; }
            EXPECT_EQ(b.skin_shares().size(), resumed > 0 ? b.particles().size() : 0u);
        }
}
