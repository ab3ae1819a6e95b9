// The fuzzer (issue 19): mutated scene files, --set values, study files and checkpoints run
// through the loader (and, for the small scenes, make_run and a few steps), in process, from a
// fixed seed, so that every case is reproducible by its number. What must hold for every case:
// no exception escapes (the loader and make_run return a SceneError; a step returns a status),
// no case takes longer than a bound, and a corrupted checkpoint is refused or read whole, never
// half-resumed. The seed corpus is the scenes under assets/scenes and tests/scenes and the
// study files under assets/studies; the cases that once failed are kept at the end as
// regression tests. `HOPPER_FUZZ_CASES=N` runs N scene cases instead of 10,000.
#include "hopper/archive.h"
#include "hopper/io/analysis.h"
#include "hopper/io/frame.h"
#include "hopper/io/h5.h"
#include "hopper/params.h"
#include "hopper/run.h"
#include "hopper/scene.h"
#include "hopper/simulation.h"

#include "sweep_study.h"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::vector<std::string> lines_of(const std::string& t) {
    std::vector<std::string> v;
    std::string l;
    std::istringstream in(t);
    while (std::getline(in, l)) v.push_back(l);
    return v;
}

std::string join(const std::vector<std::string>& v) {
    std::string s;
    for (const auto& l : v) s += l + "\n";
    return s;
}

/// Values that break loaders: extremes, non-finite numbers, wrong types, empty and huge things.
const std::vector<std::string> kBad = {
    "0", "-0", "-1", "1e308", "-1e308", "1e-308", "5e-324", "nan", "inf", "-inf", "+inf", "9223372036854775807",
    "-9223372036854775808", "99999999999999999999999", "1e20", "1e8", "0.0000001", "\"\"", "\"x\"", "\"auto\"", "true",
    "false", "[]", "[1, 2]", "[[0.001, 0.002, 1]]", "{}", "{ a = 1 }", "[nan, inf, 0]", "\"\\u0000\"", "0x7fffffff", "1979-05-27",
};

/// One mutation of a text (TOML or not): lines deleted, duplicated, swapped; truncation; a
/// number or a value replaced by a bad one; random bytes; a key renamed; a number scaled.
std::string mutate(const std::string& text, std::mt19937_64& rng) {
    auto pick = [&](std::size_t n) { return n ? std::size_t(rng() % n) : 0; };
    std::vector<std::string> L = lines_of(text);
    const int kind = int(rng() % 10);
    if (L.empty()) return text;
    switch (kind) {
        case 0: L.erase(L.begin() + std::ptrdiff_t(pick(L.size()))); return join(L);
        case 1: { const std::size_t i = pick(L.size()); L.insert(L.begin() + std::ptrdiff_t(i), L[i]); return join(L); }
        case 2: return text.substr(0, pick(text.size() + 1));
        case 3: {  // a value after '=' replaced
            for (int tries = 0; tries < 8; ++tries) {
                std::string& l = L[pick(L.size())];
                const auto eq = l.find('=');
                if (eq == std::string::npos || l[0] == '#') continue;
                l = l.substr(0, eq + 1) + " " + kBad[pick(kBad.size())];
                break;
            }
            return join(L);
        }
        case 4: {  // random bytes
            std::string s = text;
            const std::size_t at = pick(s.size() + 1), n = 1 + pick(8);
            std::string b;
            for (std::size_t k = 0; k < n; ++k) b += char(rng() & 0xff);
            return s.insert(at, b);
        }
        case 5: { std::swap(L[pick(L.size())], L[pick(L.size())]); return join(L); }
        case 6: {  // a key renamed
            std::string& l = L[pick(L.size())];
            const auto eq = l.find('=');
            if (eq != std::string::npos && eq > 0) l.insert(eq - 1, "x");
            return join(L);
        }
        case 7: {  // a number scaled by a huge or tiny factor, or negated
            for (int tries = 0; tries < 8; ++tries) {
                std::string& l = L[pick(L.size())];
                const auto eq = l.find('=');
                if (eq == std::string::npos) continue;
                try {
                    std::size_t used = 0;
                    const double x = std::stod(l.substr(eq + 1), &used);
                    const double f[] = {1e6, 1e-6, -1, 1e12, 0};
                    std::ostringstream o;
                    o.precision(17);
                    o << x * f[pick(5)];
                    l = l.substr(0, eq + 1) + " " + o.str();
                    break;
                } catch (...) {
                }
            }
            return join(L);
        }
        case 8: {  // a table header duplicated or broken
            std::string& l = L[pick(L.size())];
            if (!l.empty() && l[0] == '[') l = rng() % 2 ? l + l : l.substr(0, l.size() / 2);
            return join(L);
        }
        default: {  // two or three at once
            std::string s = text;
            const int n = 2 + int(rng() % 2);
            for (int k = 0; k < n; ++k) s = mutate(s, rng);
            return s;
        }
    }
}

struct Tally {
    long cases = 0, loaded = 0, refused = 0, stepped = 0, thrown = 0, slow = 0;
    double slowest = 0;
    std::vector<std::string> failures;
};

/// The small scenes that are also made runnable and stepped (a few ms each).
bool cheap_to_run(const hopper::Scene& s) {
    if (!s.has_hopper) return s.particles.size() <= 2000;
    return s.fill.bed_height <= 0 && s.fill.count > 0 && s.fill.count <= 400 && s.psd.lower() >= 1e-3 &&
           s.hopper.cylinder_diameter <= 0.2;
}

/// One case: load, and for a small scene make it runnable and step it. Exceptions are failures.
void one_case(const std::string& text, const std::vector<std::string>& sets, const std::string& label, Tally& t) {
    ++t.cases;
    const auto t0 = std::chrono::steady_clock::now();
    try {
        auto loaded = hopper::load_scene_text(text, "fuzz.toml", sets);
        if (auto* sc = std::get_if<hopper::Scene>(&loaded)) {
            ++t.loaded;
            if (cheap_to_run(*sc)) {
                auto made = hopper::make_run(*sc, 1);
                if (auto* r = std::get_if<hopper::RunSetup>(&made)) {
                    ++t.stepped;
                    for (int k = 0; k < 20; ++k)
                        if (r->run->advance() != hopper::StepStatus::ok) break;
                } else {
                    ++t.refused;  // refused when made runnable (a bad mesh, a dt or overlap check)
                    EXPECT_FALSE(std::get<hopper::SceneError>(made).message.empty()) << label;
                }
            }
        } else {
            ++t.refused;
            EXPECT_FALSE(std::get<hopper::SceneError>(loaded).message.empty()) << label;
        }
    } catch (const std::exception& e) {
        ++t.thrown;
        t.failures.push_back(label + ": exception " + e.what());
    } catch (...) {
        ++t.thrown;
        t.failures.push_back(label + ": unknown exception");
    }
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    t.slowest = std::max(t.slowest, dt);
    if (dt > 5.0) {
        ++t.slow;
        t.failures.push_back(label + ": took " + std::to_string(dt) + " s (bound 5 s)");
    }
}

std::vector<std::pair<std::string, std::string>> scene_corpus() {
    std::vector<std::pair<std::string, std::string>> c;
    for (const char* dir : {"/assets/scenes", "/tests/scenes"})
        for (const auto& e : fs::directory_iterator(std::string(HOPPER_SOURCE_DIR) + dir))
            if (e.path().extension() == ".toml") c.push_back({e.path().filename().string(), slurp(e.path())});
    std::sort(c.begin(), c.end());
    // ci-small again, as the small hopper whose mutations are made runnable (200 particles by count).
    c.push_back({"tiny-hopper", slurp(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml")});
    return c;
}

}  // namespace

TEST(Fuzz, MutatedScenesNeverThrowOrHang) {
    const long n = std::getenv("HOPPER_FUZZ_CASES") ? std::atol(std::getenv("HOPPER_FUZZ_CASES")) : 10000;
    const auto corpus = scene_corpus();
    std::mt19937_64 rng(20261218);
    Tally t;
    const std::vector<std::string> tiny_sets = {"fill.bed_height=0", "fill.count=200", "output.snapshots=false"};
    for (long k = 0; k < n; ++k) {
        const auto& [name, text] = corpus[std::size_t(k) % corpus.size()];
        const std::string m = mutate(text, rng);
        // The small hoppers are stepped through a count fill; the others only loaded.
        const bool small = name == "tiny-hopper" || name == "ci-small.toml";
        one_case(m, small ? tiny_sets : std::vector<std::string>{}, "case " + std::to_string(k) + " (" + name + ")", t);
    }
    std::printf("fuzz: %ld scene cases: %ld loaded (%ld made runnable and stepped 20 steps), %ld refused with a message, "
                "%ld exceptions, %ld slower than 5 s (slowest %.3f s)\n",
                t.cases, t.loaded, t.stepped, t.refused, t.thrown, t.slow, t.slowest);
    for (const auto& f : t.failures) ADD_FAILURE() << f;
    EXPECT_GT(t.refused, n / 10) << "the mutations should break most files";
    EXPECT_GT(t.stepped, 50) << "some mutated small scenes should run";
}

// --set: every key of the registry with every bad value, on the small hopper.
TEST(Fuzz, EveryKeyWithBadValuesNeverThrows) {
    const std::string base = slurp(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml");
    Tally t;
    for (const auto& spec : hopper::param_specs()) {
        std::string key = spec.key;
        for (auto& c : key)
            if (c == '*') c = 'q';
        for (std::size_t p = key.find('#'); p != std::string::npos; p = key.find('#')) key.replace(p, 1, "0");
        for (const auto& v : kBad)
            one_case(base, {"fill.bed_height=0", "fill.count=200", key + "=" + v}, "--set " + key + "=" + v, t);
    }
    std::printf("fuzz: %ld --set cases over %zu keys: %ld loaded (%ld stepped), %ld refused, %ld exceptions, slowest %.3f s\n",
                t.cases, hopper::param_specs().size(), t.loaded, t.stepped, t.refused, t.thrown, t.slowest);
    for (const auto& f : t.failures) ADD_FAILURE() << f;
}

// Study files: mutated copies of assets/studies/*.toml (scene paths made absolute), read by the
// sweep's loader: a study or an error message, never an exception.
TEST(Fuzz, MutatedStudyFilesNeverThrow) {
    const fs::path dir = fs::temp_directory_path() / "hopperdem_fuzz_studies";
    fs::create_directories(dir);
    std::vector<std::string> corpus;
    for (const auto& e : fs::directory_iterator(std::string(HOPPER_SOURCE_DIR) + "/assets/studies")) {
        std::string s = slurp(e.path());
        for (std::size_t p = s.find("\"../scenes/"); p != std::string::npos; p = s.find("\"../scenes/"))
            s.replace(p, 11, "\"" + std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/");
        corpus.push_back(s);
    }
    std::sort(corpus.begin(), corpus.end());
    std::mt19937_64 rng(7);
    long n = 0, ok = 0, refused = 0;
    for (int k = 0; k < 1000; ++k) {
        const fs::path f = dir / "study.toml";
        std::ofstream(f, std::ios::binary) << mutate(corpus[std::size_t(k) % corpus.size()], rng);
        ++n;
        try {
            auto r = hopperapp::load_study(f.string());
            if (std::holds_alternative<hopperapp::Study>(r)) ++ok;
            else {
                ++refused;
                EXPECT_FALSE(std::get<std::string>(r).empty()) << "study case " << k;
            }
        } catch (const std::exception& e) {
            ADD_FAILURE() << "study case " << k << ": exception " << e.what();
        }
    }
    std::printf("fuzz: %ld study files: %ld read, %ld refused with a message\n", n, ok, refused);
    EXPECT_GT(refused, 100);
    fs::remove_all(dir);
}

// Checkpoints cut short, with bytes flipped or zeroed: read_checkpoint refuses them (the entry
// checksums catch flipped data), or, if it reads one, the run's load takes it whole or refuses
// it; never an exception, never a crash.
TEST(Fuzz, CorruptedCheckpointsAreRefused) {
    auto loaded = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml",
                                     {"fill.bed_height=0", "fill.count=200"});
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
    const auto& scene = std::get<hopper::Scene>(loaded);
    auto made = hopper::make_run(scene, 1);
    ASSERT_TRUE(std::holds_alternative<hopper::RunSetup>(made));
    auto& run = *std::get<hopper::RunSetup>(made).run;
    for (int k = 0; k < 200; ++k) run.advance();
    hopper::Archive ar;
    run.save(ar);
    const fs::path dir = fs::temp_directory_path() / "hopperdem_fuzz_ckpt";
    fs::create_directories(dir);
    const fs::path good = dir / "good.h5";
    std::string err;
    ASSERT_TRUE(hopper::io::write_checkpoint(ar, good, err)) << err;
    const std::string bytes = slurp(good);
    std::mt19937_64 rng(11);
    long refused = 0, read_whole = 0;
    for (int k = 0; k < 400; ++k) {
        std::string b = bytes;
        switch (k % 4) {
            case 0: b.resize(rng() % b.size()); break;                           // cut short
            case 1: b[rng() % b.size()] ^= char(1 << (rng() % 8)); break;        // one bit
            case 2: { const std::size_t at = rng() % b.size(); for (std::size_t i = at; i < std::min(b.size(), at + 64); ++i) b[i] = 0; break; }
            default: for (int j = 0; j < 16; ++j) b[rng() % b.size()] = char(rng()); break;
        }
        const fs::path f = dir / "bad.h5";
        std::ofstream(f, std::ios::binary) << b;
        try {
            hopper::Archive in;
            if (!hopper::io::read_checkpoint(f, in, err)) { ++refused; continue; }
            auto fresh = hopper::make_run(scene, 1);
            auto& r2 = *std::get<hopper::RunSetup>(fresh).run;
            if (!r2.load(in).empty()) { ++refused; continue; }
            // Read whole: then it must be the good state (the flipped byte sat outside the data).
            ++read_whole;
            EXPECT_EQ(r2.sim().state_hash(), run.sim().state_hash()) << "case " << k << ": a corrupted checkpoint resumed silently";
        } catch (const std::exception& e) {
            ADD_FAILURE() << "checkpoint case " << k << ": exception " << e.what();
        }
    }
    std::printf("fuzz: 400 corrupted checkpoints: %ld refused, %ld read whole (the damage outside the data)\n", refused, read_whole);
    EXPECT_GT(refused, 200);
    fs::remove_all(dir);
}

// Cases that once failed, kept as they were found (issue 19).
TEST(Fuzz, RegressionCases) {
    Tally t;
    const std::string base = slurp(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml");
    // A fill that asks for more particles than the machine holds is refused before placement
    // (it was an out-of-memory kill): fill.count = 1e8.
    {
        auto loaded = hopper::load_scene_text(base, "big.toml", {"fill.bed_height=0", "fill.count=100000000"});
        ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
        // 1e8 particles at ~1 KiB: refused on a machine below about 130 GiB (on a larger one the
        // fill would be placed: not tried here).
        const double ram = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
        if (ram < 120.0 * 1073741824.0) {
            auto made = hopper::make_run(std::get<hopper::Scene>(loaded), 1);
            ASSERT_TRUE(std::holds_alternative<hopper::SceneError>(made));
            EXPECT_NE(std::get<hopper::SceneError>(made).message.find("fill.count"), std::string::npos)
                << std::get<hopper::SceneError>(made).message;
        }
    }
    for (const auto& f : t.failures) ADD_FAILURE() << f;
}

// STL meshes: an ASCII and a binary floor (two triangles) under two spheres, the ASCII one
// mutated as text, the binary one cut short, with random bytes, a huge triangle count, NaN or
// huge coordinates, degenerate (zero-area) triangles; and empty files. Each loaded, made
// runnable and stepped: a clear refusal or a run, never an exception or a hang.
TEST(Fuzz, DamagedStlMeshesNeverThrow) {
    const fs::path dir = fs::temp_directory_path() / ("hopperdem_fuzz_stl_" + std::to_string(getpid()));
    fs::create_directories(dir);
    const std::string scene =
        "[scene]\nname = \"mesh-fuzz\"\n[simulation]\ndt = 1e-5\nend_time = 0.01\nthreads = 1\n"
        "[materials.glass]\nyoungs_modulus = 1e7\npoisson_ratio = 0.25\ndensity = 2500\n"
        "[walls.floor]\ntype = \"mesh\"\nfile = \"" + (dir / "floor.stl").string() + "\"\n"
        "[[particles]]\nposition = [0, 0, 0.004]\ndiameter = 0.005\n"
        "[[particles]]\nposition = [0.01, 0, 0.004]\ndiameter = 0.005\n";
    const std::string ascii =
        "solid floor\n"
        " facet normal 0 0 1\n  outer loop\n   vertex -0.05 -0.05 0\n   vertex 0.05 -0.05 0\n   vertex 0.05 0.05 0\n  endloop\n endfacet\n"
        " facet normal 0 0 1\n  outer loop\n   vertex -0.05 -0.05 0\n   vertex 0.05 0.05 0\n   vertex -0.05 0.05 0\n  endloop\n endfacet\n"
        "endsolid floor\n";
    auto binary = [](const std::vector<std::array<float, 9>>& tris, std::uint32_t count) {
        std::string b(80, ' ');
        b.append(reinterpret_cast<const char*>(&count), 4);
        for (const auto& t : tris) {
            const float n[3] = {0, 0, 1};
            b.append(reinterpret_cast<const char*>(n), 12);
            b.append(reinterpret_cast<const char*>(t.data()), 36);
            b.append(2, '\0');
        }
        return b;
    };
    const std::vector<std::array<float, 9>> good = {{-0.05f, -0.05f, 0, 0.05f, -0.05f, 0, 0.05f, 0.05f, 0},
                                                    {-0.05f, -0.05f, 0, 0.05f, 0.05f, 0, -0.05f, 0.05f, 0}};
    std::mt19937_64 rng(13);
    Tally t;
    for (int k = 0; k < 600; ++k) {
        std::string stl;
        switch (k % 8) {
            case 0: case 1: stl = mutate(ascii, rng); break;
            case 2: { stl = binary(good, 2); stl.resize(rng() % stl.size()); break; }
            case 3: { stl = binary(good, 2); for (int j = 0; j < 8; ++j) stl[84 + rng() % (stl.size() - 84)] = char(rng()); break; }
            case 4: stl = binary(good, std::uint32_t(rng() % 2 ? 0xffffffffu : 1000000000u)); break;
            case 5: {
                auto tr = good;
                const float bad[] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(), 3e38f, -3e38f};
                tr[rng() % 2][rng() % 9] = bad[rng() % 4];
                stl = binary(tr, 2);
                break;
            }
            case 6: { auto tr = good; for (auto& v : tr[rng() % 2]) v = 0.01f; stl = binary(tr, 2); break; }  // zero area
            default: stl = k % 16 == 7 ? std::string() : std::string(1 + rng() % 83, 'x'); break;          // empty, no header
        }
        std::ofstream(dir / "floor.stl", std::ios::binary) << stl;
        one_case(scene, {}, "stl case " + std::to_string(k), t);
    }
    std::printf("fuzz: %ld damaged STL meshes: %ld loaded (%ld stepped), %ld refused, %ld exceptions, slowest %.3f s\n", t.cases,
                t.loaded, t.stepped, t.refused, t.thrown, t.slowest);
    for (const auto& f : t.failures) ADD_FAILURE() << f;
    EXPECT_GT(t.refused, 100);
    EXPECT_GT(t.stepped, 50);
    fs::remove_all(dir);
}

// Run files (run.h5) cut short, with bits flipped, bytes zeroed or randomised, fed to the
// analysis (`hopperdem analyze`, output.analyze) and to a resume's reopen: a clear refusal or
// a result, never an exception or a crash (the sanitizer lane runs this too). A finished run's
// file is sealed (a whole-file checksum in its user block): a damaged sealed file is refused
// before HDF5 parses it, and one that reads must give the good file's numbers. A file without
// the seal (a run killed with SIGKILL) is parsed: the per-dataset checksums refuse flipped data.
namespace {
/// A sealed run file's bytes as a run still writing it (or killed) leaves them: the user block
/// says "hopperdem-run open" (docs/output-format.md).
std::string as_open(std::string b) {
    const std::string open_tag = "hopperdem-run open\n";
    std::fill(b.begin(), b.begin() + 64, '\0');
    std::copy(open_tag.begin(), open_tag.end(), b.begin());
    return b;
}

fs::path make_run_file(const fs::path& dir) {
    auto loaded = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml",
                                     {"fill.bed_height=0", "fill.count=300"});
    EXPECT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
    const auto& scene = std::get<hopper::Scene>(loaded);
    auto made = hopper::make_run(scene, 1);
    EXPECT_TRUE(std::holds_alternative<hopper::RunSetup>(made));
    auto& run = *std::get<hopper::RunSetup>(made).run;
    hopper::io::RunFile rf;
    std::string err;
    hopper::io::RunMeta meta;
    meta.scene_name = "ci-small";
    meta.hopper = {{"cone_height_m", 0.0101}};
    const fs::path f = dir / "run.h5";
    EXPECT_TRUE(rf.create(f, meta, err)) << err;
    std::vector<double> t, m;
    std::size_t index = 0;
    for (long s = 0; s < 400000 && index < 6; ++s) {
        if (run.advance() != hopper::StepStatus::ok) break;
        const auto* h = run.hopper();
        if (h->time_since_open() > 0 && s % 400 == 0) {
            hopper::io::SnapshotFrame fr;
            hopper::io::take_frame(run.sim(), h, fr);
            fr.index = index++;
            EXPECT_TRUE(rf.write_snapshot(fr, err)) << err;
            t.push_back(fr.time_since_open);
            m.push_back(fr.discharged_mass + 1e-6);  // (the table's last row is the total)
        }
    }
    EXPECT_EQ(index, 6u);
    EXPECT_TRUE(rf.write_table("/discharge", {{"t_s", t}, {"mass_kg", m}}, err)) << err;
    rf.close();
    return f;
}
}  // namespace

TEST(Fuzz, DamagedRunFilesAreRefusedOrReadWhole) {
    const fs::path dir = fs::temp_directory_path() / "hopperdem_fuzz_run";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const fs::path good = make_run_file(dir);
    hopper::io::AnalysisSpec spec;
    spec.mass_fraction = 1.0;
    hopper::io::AnalysisResult want;
    std::string err;
    ASSERT_TRUE(hopper::io::analyze_run(good, spec, want, err)) << err;
    ASSERT_GT(want.snapshots, 0u);
    const std::string sealed = slurp(good);
    // The same file without its seal: what a run killed mid-way leaves.
    ASSERT_EQ(sealed.compare(0, 20, "hopperdem-run fnv1a "), 0) << "the run file is not sealed";
    const std::string unsealed = as_open(sealed);
    std::mt19937_64 rng(23);
    long refused = 0, same = 0, read_other = 0, library_crashes = 0, library_hangs = 0;
    const int cases = 800;
    for (int k = 0; k < cases; ++k) {
        const bool seal = k % 2 == 0;
        std::string b = seal ? sealed : unsealed;
        switch ((k / 2) % 4) {
            case 0: b.resize(rng() % b.size()); break;
            case 1: b[rng() % b.size()] ^= char(1 << (rng() % 8)); break;
            case 2: { const std::size_t at = rng() % b.size(); for (std::size_t i = at; i < std::min(b.size(), at + 64); ++i) b[i] = 0; break; }
            default: for (int j = 0; j < 16; ++j) b[rng() % b.size()] = char(rng()); break;
        }
        const fs::path f = dir / "bad.h5";
        std::ofstream(f, std::ios::binary | std::ios::trunc) << b;
        try {
            hopper::io::AnalysisResult got;
            err.clear();
            if (!hopper::io::analyze_run(f, spec, got, err)) {
                EXPECT_FALSE(err.empty()) << "case " << k << ": refused without a reason";
                ++refused;
                if (err.find("HDF5 library failed") != std::string::npos) ++library_crashes;
                if (err.find("did not end") != std::string::npos) ++library_hangs;
            } else if (got.snapshots == want.snapshots && got.vr == want.vr && got.abs_wr == want.abs_wr &&
                       got.mass_total == want.mass_total && got.angle_map_deg == want.angle_map_deg) {
                ++same;
            } else {
                ++read_other;
                // Neither a sealed file nor an unsealed one (its datasets and attributes carry
                // checksums) reads to other numbers.
                ADD_FAILURE() << "case " << k << (seal ? " (sealed)" : " (unsealed)") << ": a damaged run file was analysed to other numbers";
            }
            hopper::io::RunFile rf;  // a resume reopens the file: refused or opened, never a crash
            err.clear();
            if (rf.reopen(f, 1e9, err)) rf.close(); else EXPECT_FALSE(err.empty()) << "case " << k;
        } catch (const std::exception& e) {
            ADD_FAILURE() << "run file case " << k << ": exception " << e.what();
        }
    }
    std::printf("fuzz: %d damaged run files (half sealed): %ld refused (%ld where libhdf5 crashed in the checking child, %ld where it "
                "hung), %ld read to the same numbers, %ld read to other numbers\n",
                cases, refused, library_crashes, library_hangs, same, read_other);
    EXPECT_GT(refused, cases / 2);
    fs::remove_all(dir);
}

// The child that reads an unsealed run file first: a crash or a hang of the library there
// (injected: HOPPER_FAULT_PROBE) is a refusal with the cause, and the caller goes on.
TEST(Fuzz, UnsealedRunFileProbeSurvivesALibraryCrashOrHang) {
    const fs::path dir = fs::temp_directory_path() / "hopperdem_fuzz_probe";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const fs::path good = make_run_file(dir);
    const std::string b = as_open(slurp(good));
    const fs::path f = dir / "open.h5";
    std::ofstream(f, std::ios::binary | std::ios::trunc) << b;
    EXPECT_EQ(hopper::io::RunReader::probe(f), "");  // the intact open file reads whole
    setenv("HOPPER_FAULT_PROBE", "crash", 1);
    const std::string crash = hopper::io::RunReader::probe(f);
    setenv("HOPPER_FAULT_PROBE", "hang", 1);
    setenv("HOPPER_PROBE_LIMIT_S", "0.5", 1);
    const auto t0 = std::chrono::steady_clock::now();
    const std::string hang = hopper::io::RunReader::probe(f);
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    unsetenv("HOPPER_FAULT_PROBE");
    unsetenv("HOPPER_PROBE_LIMIT_S");
    // (signal 11; 6 under ASan, whose handler takes the SIGSEGV and aborts)
    EXPECT_NE(crash.find("the HDF5 library failed on it (signal "), std::string::npos) << crash;
    EXPECT_NE(hang.find("did not end"), std::string::npos) << hang;
    EXPECT_LT(waited, 5.0);
    hopper::io::AnalysisSpec spec;
    spec.mass_fraction = 1.0;
    hopper::io::AnalysisResult r;
    std::string err;
    EXPECT_TRUE(hopper::io::analyze_run(f, spec, r, err)) << err;
    fs::remove_all(dir);
}

// The run-file cases that once analysed to other numbers or hung (session 9), rebuilt with the
// HDF5 API on an intact file (the fuzzer's own bytes change with the build): an attribute of a
// snapshot changed behind its checksum, a snapshot's count that disagrees with its datasets,
// the discharge table's values changed behind theirs, and the /hopper cone height. Each is
// refused by analyze_run, sealed or not (an edit through HDF5 leaves the seal stale: refused
// before parsing; the same file unsealed: refused by the checksums).
TEST(Fuzz, RunFileRegressionCases) {
    const fs::path dir = fs::temp_directory_path() / "hopperdem_fuzz_run_regr";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const fs::path good = make_run_file(dir);
    const std::string bytes = slurp(good);
    struct Edit { const char* what; const char* object; const char* attr; const char* dataset; };
    const Edit edits[] = {
        {"a snapshot's time since opening", "/snapshots/000002", "time_since_open_s", nullptr},
        {"a snapshot's count", "/snapshots/000001", "count", nullptr},
        {"a snapshot's discharged mass", "/snapshots/000003", "discharged_mass_kg", nullptr},
        {"the hopper's cone height", "/hopper", "cone_height_m", nullptr},
        {"the discharge table", nullptr, nullptr, "/discharge/mass_kg"},
    };
    hopper::io::AnalysisSpec spec;
    spec.mass_fraction = 1.0;
    for (const auto& e : edits)
        for (bool sealed : {true, false}) {
            const fs::path f = dir / "edited.h5";
            const std::string b = sealed ? bytes : as_open(bytes);
            std::ofstream(f, std::ios::binary | std::ios::trunc) << b;
            {
                const hid_t h = H5Fopen(f.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
                ASSERT_GE(h, 0);
                if (e.attr) {
                    const hid_t o = H5Oopen(h, e.object, H5P_DEFAULT);
                    const hid_t a = H5Aopen(o, e.attr, H5P_DEFAULT);
                    double v = 0;
                    ASSERT_GE(H5Aread(a, H5T_NATIVE_DOUBLE, &v), 0) << e.what;
                    v = v * 1.5 + 1;
                    ASSERT_GE(H5Awrite(a, H5T_NATIVE_DOUBLE, &v), 0) << e.what;
                    H5Aclose(a);
                    H5Oclose(o);
                } else {
                    const hid_t d = H5Dopen2(h, e.dataset, H5P_DEFAULT);
                    std::vector<double> v(std::size_t(H5Sget_simple_extent_npoints(H5Dget_space(d))));
                    ASSERT_GE(H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
                    v.back() *= 2;
                    ASSERT_GE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
                    H5Dclose(d);
                }
                H5Fclose(h);
            }
            hopper::io::AnalysisResult r;
            std::string err;
            EXPECT_FALSE(hopper::io::analyze_run(f, spec, r, err)) << e.what << (sealed ? " (sealed)" : " (unsealed)");
            EXPECT_FALSE(err.empty()) << e.what;
        }
    fs::remove_all(dir);
}
