// Output and restart: the HDF5 run file and checkpoints read back what was written; a run
// checkpointed and continued gives the same bits as the uninterrupted one (ci-small through the
// fill into the discharge, across neighbour rebuilds, with tangential history); SIGINT and
// SIGKILL leave a readable checkpoint; the VTK files read back with VTK's own readers; the
// XDMF sidecar names datasets that exist with its dimensions; the analysis returns the known
// values of a synthetic velocity field.
#include "hopper/fields.h"
#include "hopper/io/analysis.h"
#include "hopper/io/h5.h"
#include "hopper/io/vtk.h"
#include "hopper/scene.h"

#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkXMLGenericDataObjectReader.h>
#include <vtkXMLPolyDataReader.h>

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;
using hopper::Vec3;

namespace {

const std::string kCiSmall = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";

hopper::RunSetup make(const std::vector<std::string>& sets = {}, int threads = 2) {
    auto loaded = hopper::load_scene(kCiSmall, sets);
    EXPECT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
    auto made = hopper::make_run(std::get<hopper::Scene>(loaded), threads);
    EXPECT_TRUE(std::holds_alternative<hopper::RunSetup>(made));
    return std::move(std::get<hopper::RunSetup>(made));
}

fs::path fresh_dir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("hopperdem_io_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

std::string slurp(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// Starts hopperdem with these arguments (stdout and stderr into log); returns its pid.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log) {
    const pid_t pid = ::fork();
    if (pid == 0) {
        std::FILE* f = std::freopen(log.c_str(), "w", stdout);
        (void)f;
        ::dup2(::fileno(stdout), 2);
        std::vector<char*> argv;
        std::string bin = HOPPERDEM_BIN;
        argv.push_back(bin.data());
        std::vector<std::string> copy = args;
        for (auto& a : copy) argv.push_back(a.data());
        argv.push_back(nullptr);
        ::execv(bin.c_str(), argv.data());
        std::_Exit(127);
    }
    return pid;
}

int wait_exit(pid_t pid) {
    int st = 0;
    ::waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

int run_cli(const std::string& args, std::string* output = nullptr) {
    const auto log = fs::temp_directory_path() / ("hopperdem_io_cli_" + std::to_string(::getpid()) + ".log");
    const int rc = std::system((std::string(HOPPERDEM_BIN) + " " + args + " > " + log.string() + " 2>&1").c_str());
    if (output) *output = slurp(log);
    return WEXITSTATUS(rc);
}

std::string json_string(const std::string& json, const std::string& key) {
    std::smatch m;
    if (std::regex_search(json, m, std::regex("\"" + key + "\": \"([^\"]*)\""))) return m[1];
    return "";
}

bool wait_for(const std::function<bool()>& cond, double seconds) {
    const auto t0 = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
        if (cond()) return true;
        std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    return false;
}

}  // namespace

TEST(Io, SnapshotAndCheckpointRoundTrip) {
    auto run = make();
    for (int s = 0; s < 3000; ++s) ASSERT_EQ(run.hopper()->advance(), hopper::StepStatus::ok);
    auto& sim = run.sim();
    sim.set_force_recording(true);
    sim.refresh_forces();
    const fs::path dir = fresh_dir("roundtrip");
    // A snapshot: every field of the registry reads back equal to what was written.
    hopper::io::SnapshotFrame fr;
    hopper::io::take_frame(sim, run.hopper(), fr);
    ASSERT_EQ(fr.columns.size(), hopper::snapshot_fields().size());
    for (const char* name : {"position", "velocity", "angular_velocity", "diameter", "collision_force", "id"})
        EXPECT_NE(fr.column(name), nullptr) << name;
    hopper::io::RunFile rf;
    std::string err;
    hopper::io::RunMeta meta;
    meta.scene_name = "ci-small";
    meta.scene_text = slurp(kCiSmall);
    meta.hopper = {{"cone_height_m", 0.0101}};
    ASSERT_TRUE(rf.create(dir / "run.h5", meta, err)) << err;
    ASSERT_TRUE(rf.write_snapshot(fr, err)) << err;
    rf.close();
    hopper::io::RunReader rd;
    ASSERT_TRUE(rd.open(dir / "run.h5", err)) << err;
    ASSERT_EQ(rd.snapshots().size(), 1u);
    const auto& info = rd.snapshots()[0];
    EXPECT_EQ(info.time, sim.time());
    EXPECT_EQ(info.step, sim.steps());
    EXPECT_EQ(info.count, sim.particles().size());
    for (const auto& c : fr.columns) {
        if (c.field->store == hopper::FieldStore::u32) {
            std::vector<std::uint32_t> ids;
            ASSERT_TRUE(rd.read_ids(info, ids, err)) << err;
            EXPECT_EQ(ids, sim.particles().id);
            continue;
        }
        std::vector<float> back;
        ASSERT_TRUE(rd.read(info, std::string(c.field->name), back, err)) << err;
        EXPECT_EQ(back, c.values) << c.field->name;
    }
    // The forces are really recorded (not the zeros of an empty array).
    float fmax = 0;
    for (float f : fr.column("collision_force")->values) fmax = std::max(fmax, f);
    EXPECT_GT(fmax, 0.0f);
    std::string text;
    ASSERT_TRUE(rd.read_text("/scene/text", text, err)) << err;
    EXPECT_EQ(text, meta.scene_text);
    double hc = 0;
    EXPECT_TRUE(rd.read_attribute("/hopper", "cone_height_m", hc));
    EXPECT_EQ(hc, 0.0101);
    // A checkpoint: every entry reads back with the same bytes.
    hopper::Archive ar, back;
    run.hopper()->save(ar);
    ASSERT_TRUE(hopper::io::write_checkpoint(ar, dir / "checkpoint.h5", err)) << err;
    EXPECT_FALSE(fs::exists(dir / "checkpoint.h5.tmp"));
    ASSERT_TRUE(hopper::io::read_checkpoint(dir / "checkpoint.h5", back, err)) << err;
    ASSERT_EQ(back.entries().size(), ar.entries().size());
    for (const auto& [name, e] : ar.entries()) {
        const auto* b = back.find(name);
        ASSERT_NE(b, nullptr) << name;
        EXPECT_EQ(b->type, e.type) << name;
        EXPECT_EQ(b->rows, e.rows) << name;
        EXPECT_EQ(b->cols, e.cols) << name;
        EXPECT_EQ(b->bytes, e.bytes) << name;
    }
    // Tangential history is present and part of it.
    std::vector<Vec3> hist;
    ASSERT_TRUE(back.get("sim/pairs/hist", hist));
    std::size_t nonzero = 0;
    for (const auto& h : hist) nonzero += h.squaredNorm() > 0;
    EXPECT_GT(nonzero, 10u);
    // A file that is not a checkpoint is refused with a message.
    hopper::Archive junk;
    EXPECT_FALSE(hopper::io::read_checkpoint(dir / "run.h5", junk, err));
    EXPECT_NE(err.find("not a hopperdem checkpoint"), std::string::npos) << err;
    fs::remove_all(dir);
}

TEST(Io, ResumedRunMatchesUninterruptedBitForBit) {
    // Uninterrupted run A, checkpointed mid-fill (to a file) and again just after opening.
    auto a = make();
    auto& sa = a.sim();
    const fs::path dir = fresh_dir("resume");
    std::string err;
    const std::uint64_t k1 = 6000;
    while (sa.steps() < k1) ASSERT_EQ(a.hopper()->advance(), hopper::StepStatus::ok);
    ASSERT_EQ(a.hopper()->phase(), hopper::HopperRun::Phase::filling);
    {
        hopper::Archive ar;
        a.hopper()->save(ar);
        ASSERT_TRUE(hopper::io::write_checkpoint(ar, dir / "fill.h5", err)) << err;
    }
    std::size_t hist_nonzero = 0;
    for (const auto& h : sa.pair_list().hist) hist_nonzero += h.squaredNorm() > 0;
    EXPECT_GT(hist_nonzero, 100u) << "tangential history present at the checkpoint";
    const std::size_t rebuilds_at_k1 = sa.profile().rebuilds;
    std::size_t loose_at_checkpoints = sa.loose_pairs().size();
    // The steps at which the neighbour lists are rebuilt: the same schedule after a resume (the
    // positions at the last build are part of the checkpoint).
    auto advance = [](hopper::RunSetup& r, std::vector<std::uint64_t>& rebuild_steps) {
        const std::size_t before = r.sim().profile().rebuilds;
        const auto st = r.hopper()->advance();
        if (r.sim().profile().rebuilds != before) rebuild_steps.push_back(r.sim().steps());
        return st;
    };
    std::vector<std::uint64_t> sched_a, sched_b, sched_c;
    while (a.hopper()->phase() == hopper::HopperRun::Phase::filling) ASSERT_EQ(advance(a, sched_a), hopper::StepStatus::ok);
    const std::uint64_t k2 = sa.steps() + 500;
    while (sa.steps() < k2) ASSERT_EQ(advance(a, sched_a), hopper::StepStatus::ok);
    hopper::Archive at_k2;
    a.hopper()->save(at_k2);
    loose_at_checkpoints += sa.loose_pairs().size();
    const std::size_t sched_a_k2 = sched_a.size();
    const std::uint64_t end = k2 + 9000;  // about 0.16 s: the first particles fall 5 cm below the outlet and are removed
    while (sa.steps() < end) ASSERT_EQ(advance(a, sched_a), hopper::StepStatus::ok);
    ASSERT_EQ(a.hopper()->phase(), hopper::HopperRun::Phase::discharging);
    EXPECT_GT(sa.profile().rebuilds, rebuilds_at_k1 + 10) << "the continuation crosses neighbour rebuilds";
    EXPECT_GT(a.hopper()->results().count_discharged, 0u) << "particles have left (removal and list compaction)";

    // B: a fresh run of the same scene, loaded from the mid-fill checkpoint file.
    auto b = make();
    hopper::Archive ar;
    ASSERT_TRUE(hopper::io::read_checkpoint(dir / "fill.h5", ar, err)) << err;
    ASSERT_EQ(b.hopper()->load(ar), "");
    EXPECT_EQ(b.sim().steps(), k1);
    while (b.sim().steps() < end) ASSERT_EQ(advance(b, sched_b), hopper::StepStatus::ok);
    EXPECT_EQ(sched_b, sched_a);
    EXPECT_EQ(b.sim().state_hash(), sa.state_hash());
    EXPECT_EQ(b.sim().particles().size(), sa.particles().size());
    EXPECT_EQ(b.sim().particles().id, sa.particles().id);
    EXPECT_EQ(b.sim().pair_list().hist.size(), sa.pair_list().hist.size());
    EXPECT_TRUE(b.sim().pair_list().hist == sa.pair_list().hist);
    EXPECT_TRUE(b.sim().wall_list().hist == sa.wall_list().hist);
    EXPECT_EQ(b.sim().profile().rebuilds, sa.profile().rebuilds);
    // The local list updates' loose pairs (simulation.skin_local_max) cross the checkpoints too.
    EXPECT_GT(loose_at_checkpoints, 0u) << "a checkpoint should hold loose pairs";
    EXPECT_GT(sa.profile().local_updates, 100u);
    EXPECT_EQ(b.sim().loose_pairs().j, sa.loose_pairs().j);
    EXPECT_TRUE(b.sim().loose_pairs().hist == sa.loose_pairs().hist);
    EXPECT_EQ(b.hopper()->results().mass_discharged, a.hopper()->results().mass_discharged);
    EXPECT_EQ(b.hopper()->series().size(), a.hopper()->series().size());

    // C: from the checkpoint in the discharge (in memory).
    auto c = make();
    ASSERT_EQ(c.hopper()->load(at_k2), "");
    while (c.sim().steps() < end) ASSERT_EQ(advance(c, sched_c), hopper::StepStatus::ok);
    EXPECT_EQ(sched_c, std::vector<std::uint64_t>(sched_a.begin() + std::ptrdiff_t(sched_a_k2), sched_a.end()));
    EXPECT_EQ(c.sim().state_hash(), sa.state_hash());

    // A checkpoint of another scene is refused.
    auto d = make({"hopper.cylinder_top=0.7"});
    EXPECT_NE(d.hopper()->load(ar), "");
    fs::remove_all(dir);
}

// The batched fill (fill.batch_height) resumes bit for bit from a checkpoint written while a
// batch is falling: the batches still to place, the release clock and the generator come back.
TEST(Io, BatchedFillResumesBitForBit) {
    const std::vector<std::string> sets = {"fill.batch_height=0.04"};
    auto a = make(sets);
    auto& sa = a.sim();
    // Checkpoint while batch 2 falls (a fresh run's own state is that of batch 1).
    while (a.hopper()->batches() < 2) ASSERT_EQ(a.hopper()->advance(), hopper::StepStatus::ok);
    const std::uint64_t k1 = sa.steps() + 500;
    while (sa.steps() < k1) ASSERT_EQ(a.hopper()->advance(), hopper::StepStatus::ok);
    ASSERT_EQ(a.hopper()->batches(), 2);
    hopper::Archive ar;
    a.hopper()->save(ar);
    const std::string log_at_save = a.hopper()->log();
    // On past the release of batch 3 (after the checkpoint).
    while (a.hopper()->batches() < 3) ASSERT_EQ(a.hopper()->advance(), hopper::StepStatus::ok) << a.hopper()->log();
    const std::uint64_t end = sa.steps() + 500;
    while (sa.steps() < end) ASSERT_EQ(a.hopper()->advance(), hopper::StepStatus::ok);
    auto b = make(sets);
    ASSERT_EQ(b.hopper()->load(ar), "");
    EXPECT_EQ(b.hopper()->log(), log_at_save);
    while (b.sim().steps() < end) ASSERT_EQ(b.hopper()->advance(), hopper::StepStatus::ok);
    EXPECT_EQ(b.hopper()->batches(), a.hopper()->batches());
    EXPECT_EQ(b.sim().particles().id, sa.particles().id);
    EXPECT_EQ(b.sim().state_hash(), sa.state_hash());
    EXPECT_EQ(b.hopper()->log(), a.hopper()->log());
    EXPECT_EQ(b.hopper()->fill_peak_overlap(), a.hopper()->fill_peak_overlap());
}

TEST(Io, SigintWritesCheckpointAndResumeMatchesUninterrupted) {
    const std::vector<std::string> sets = {"--set", "discharge.max_time=0.25", "--set", "output.checkpoint_every=0",
                                           "--set", "output.analyze=false", "--threads", "2", "--quiet"};
    // The uninterrupted run.
    const fs::path full = fresh_dir("full");
    std::vector<std::string> args = {"run", kCiSmall, "--out", full.string()};
    args.insert(args.end(), sets.begin(), sets.end());
    ASSERT_EQ(wait_exit(spawn(args, full / "log.txt")), 0) << slurp(full / "log.txt");
    const std::string hash_full = json_string(slurp(full / "summary.json"), "state_hash");
    ASSERT_FALSE(hash_full.empty());
    // The interrupted one: SIGINT once it has written a few snapshots.
    const fs::path part = fresh_dir("part");
    args = {"run", kCiSmall, "--out", part.string()};
    args.insert(args.end(), sets.begin(), sets.end());
    const pid_t pid = spawn(args, part / "log.txt");
    ASSERT_TRUE(wait_for([&] { return fs::exists(part / "vtk" / "particles_000004.vtp"); }, 120));
    ::kill(pid, SIGINT);
    EXPECT_EQ(wait_exit(pid), 0) << slurp(part / "log.txt");
    const std::string summary = slurp(part / "summary.json");
    EXPECT_EQ(json_string(summary, "status"), "interrupted") << summary;
    hopper::Archive ar;
    std::string err;
    ASSERT_TRUE(hopper::io::read_checkpoint(part / "checkpoint.h5", ar, err)) << err;
    // A new run into the directory of the interrupted one is refused (it would overwrite it).
    std::string out;
    EXPECT_EQ(run_cli("run " + kCiSmall + " --out " + part.string() + " --quiet", &out), 2);
    EXPECT_NE(out.find("holds an interrupted run"), std::string::npos) << out;
    // Resume: the same bits at the end.
    ASSERT_EQ(run_cli("run --resume " + part.string() + " --threads 2 --quiet", &out), 0) << out;
    const std::string resumed = slurp(part / "summary.json");
    EXPECT_EQ(json_string(resumed, "status"), "completed");
    EXPECT_EQ(json_string(resumed, "state_hash"), hash_full);
    EXPECT_EQ(slurp(part / "discharge.csv"), slurp(full / "discharge.csv"));
    // The run file of the resumed run lists the same snapshots at the same times.
    hopper::io::RunReader ra, rb;
    ASSERT_TRUE(ra.open(full / "run.h5", err)) << err;
    ASSERT_TRUE(rb.open(part / "run.h5", err)) << err;
    ASSERT_EQ(ra.snapshots().size(), rb.snapshots().size());
    for (std::size_t k = 0; k < ra.snapshots().size(); ++k) EXPECT_EQ(ra.snapshots()[k].time, rb.snapshots()[k].time);
    std::vector<float> xa, xb;
    ASSERT_TRUE(ra.read(ra.snapshots().back(), "position", xa, err));
    ASSERT_TRUE(rb.read(rb.snapshots().back(), "position", xb, err));
    EXPECT_EQ(xa, xb);
    // A finished run is not resumed again; a directory without a checkpoint is bad input.
    EXPECT_EQ(run_cli("run --resume " + part.string(), &out), 2);
    EXPECT_NE(out.find("finished"), std::string::npos) << out;
    const fs::path empty = fresh_dir("empty");
    EXPECT_EQ(run_cli("run --resume " + empty.string(), &out), 2);
    EXPECT_NE(out.find("no checkpoint.h5"), std::string::npos) << out;
    EXPECT_TRUE(fs::is_empty(empty)) << "bad input writes nothing";
    fs::remove_all(full);
    fs::remove_all(part);
    fs::remove_all(empty);
}

TEST(Io, SigtermWritesCheckpointAndExitsZero) {
    const fs::path dir = fresh_dir("term");
    const pid_t pid = spawn({"run", kCiSmall, "--out", dir.string(), "--set", "output.checkpoint_every=0", "--threads", "2",
                             "--quiet"},
                            dir / "log.txt");
    ASSERT_TRUE(wait_for([&] { return fs::exists(dir / "vtk" / "particles_000001.vtp"); }, 120)) << slurp(dir / "log.txt");
    EXPECT_FALSE(fs::exists(dir / "checkpoint.h5")) << "no periodic checkpoints with checkpoint_every = 0";
    ::kill(pid, SIGTERM);
    EXPECT_EQ(wait_exit(pid), 0) << slurp(dir / "log.txt");
    hopper::Archive ar;
    std::string err;
    EXPECT_TRUE(hopper::io::read_checkpoint(dir / "checkpoint.h5", ar, err)) << err;
    std::uint64_t finished = 1;
    EXPECT_TRUE(ar.get_scalar("run/finished", finished));
    EXPECT_EQ(finished, 0u);
    EXPECT_EQ(json_string(slurp(dir / "summary.json"), "status"), "interrupted");
    fs::remove_all(dir);
}

TEST(Io, SigkillWhileWritingLeavesReadableCheckpoint) {
    const fs::path dir = fresh_dir("kill");
    // Checkpoints every 4 ms of simulated time: the writer is often in the middle of one.
    const pid_t pid = spawn({"run", kCiSmall, "--out", dir.string(), "--set", "output.checkpoint_every=0.004", "--set",
                             "output.snapshot_every=0.02", "--set", "discharge.max_time=0.05", "--set", "output.analyze=false",
                             "--threads", "2", "--quiet"},
                            dir / "log.txt");
    ASSERT_TRUE(wait_for([&] { return fs::exists(dir / "checkpoint.h5"); }, 120)) << slurp(dir / "log.txt");
    // Kill it while a checkpoint is being written (its temporary file exists), or after 20 s.
    const bool mid_write = wait_for([&] { return fs::exists(dir / "checkpoint.h5.tmp"); }, 20);
    ::kill(pid, SIGKILL);
    RecordProperty("killed_while_writing_checkpoint", mid_write ? "yes" : "no");
    EXPECT_EQ(wait_exit(pid), 128 + SIGKILL);
    hopper::Archive ar;
    std::string err;
    EXPECT_TRUE(hopper::io::read_checkpoint(dir / "checkpoint.h5", ar, err)) << err << " (killed mid-write: " << mid_write << ")";
    std::uint64_t steps = 0;
    EXPECT_TRUE(ar.get_scalar("sim/steps", steps));
    EXPECT_GT(steps, 0u);
    // --set cannot change a resumed run (bad input, exit 2, the checkpoint untouched).
    std::string out;
    const auto before = fs::last_write_time(dir / "checkpoint.h5");
    EXPECT_EQ(run_cli("run --resume " + dir.string() + " --set discharge.max_time=0.05 --quiet", &out), 2);
    EXPECT_NE(out.find("--set cannot change a resumed run"), std::string::npos) << out;
    EXPECT_EQ(fs::last_write_time(dir / "checkpoint.h5"), before);
    // And the run continues from it to its end (run.h5 may have been cut short: the resume copes).
    EXPECT_EQ(run_cli("run --resume " + dir.string() + " --quiet", &out), 0) << out;
    EXPECT_EQ(json_string(slurp(dir / "summary.json"), "status"), "completed");
    fs::remove_all(dir);
}

// The .vtp files are inline binary (zlib), never appended data: ParaView 5.11 with Debian 12's
// security-updated expat (2.5.0-1+deb12u4) fails on appended data, raw or base64, with "not
// well-formed (invalid token)" and shows 0 points (issue 19; docs/output-format.md has the
// check with ParaView's own reader). Debian's VTK 9.1 reads both, so Io.VtkAndXdmfReadBack
// cannot tell: this test looks at the layout.
TEST(Io, VtpFilesAreInlineBinaryForParaView511) {
    auto run = make();
    for (int s = 0; s < 200; ++s) ASSERT_EQ(run.hopper()->advance(), hopper::StepStatus::ok);
    const fs::path dir = fresh_dir("vtp_layout");
    hopper::io::SnapshotFrame fr;
    hopper::io::take_frame(run.sim(), run.hopper(), fr);
    std::string err;
    ASSERT_TRUE(hopper::io::write_vtp(dir / "particles.vtp", fr, err)) << err;
    ASSERT_TRUE(hopper::io::write_walls_vtp(dir / "walls.vtp", run.sim().model().walls, err)) << err;
    for (const char* name : {"particles.vtp", "walls.vtp"}) {
        const std::string text = slurp(dir / name);
        EXPECT_EQ(text.find("<AppendedData"), std::string::npos) << name;
        EXPECT_EQ(text.find("format=\"appended\""), std::string::npos) << name;
        EXPECT_NE(text.find("format=\"binary\""), std::string::npos) << name;
        EXPECT_NE(text.find("compressor=\"vtkZLibDataCompressor\""), std::string::npos) << name;
        // And VTK's reader still reads every point.
        vtkNew<vtkXMLPolyDataReader> r;
        r->SetFileName((dir / name).c_str());
        r->Update();
        EXPECT_GT(r->GetOutput()->GetNumberOfPoints(), 0) << name;
    }
    vtkNew<vtkXMLPolyDataReader> r;
    r->SetFileName((dir / "particles.vtp").c_str());
    r->Update();
    EXPECT_EQ(r->GetOutput()->GetNumberOfPoints(), vtkIdType(fr.count));
    fs::remove_all(dir);
}

TEST(Io, VtkAndXdmfReadBack) {
    const fs::path dir = fresh_dir("vtk");
    std::string out;
    ASSERT_EQ(run_cli("run " + kCiSmall + " --out " + dir.string() +
                          " --set discharge.max_time=0.1 --set output.snapshot_every=0.1 --set output.analyze=false --quiet",
                      &out),
              0)
        << out;
    hopper::io::RunReader rd;
    std::string err;
    ASSERT_TRUE(rd.open(dir / "run.h5", err)) << err;
    ASSERT_GE(rd.snapshots().size(), 3u);
    // The .pvd: every data set reads with VTK's own reader; part 0 has the particles with the
    // registry's arrays, part 1 the walls.
    const std::string pvd = slurp(dir / "particles.pvd");
    std::regex ds("<DataSet timestep=\"([^\"]+)\" group=\"\" part=\"([01])\" file=\"([^\"]+)\"/>");
    std::size_t k = 0, walls = 0;
    for (auto it = std::sregex_iterator(pvd.begin(), pvd.end(), ds); it != std::sregex_iterator(); ++it) {
        const std::string file = (*it)[3];
        vtkNew<vtkXMLGenericDataObjectReader> r;
        r->SetFileName((dir / file).c_str());
        r->Update();
        auto* pd = vtkPolyData::SafeDownCast(r->GetOutput());
        ASSERT_NE(pd, nullptr) << file;
        if ((*it)[2] == "1") {
            ++walls;
            EXPECT_GT(pd->GetNumberOfPolys(), 100) << file;
            EXPECT_NE(pd->GetCellData()->GetArray("wall_index"), nullptr);
            continue;
        }
        ASSERT_LT(k, rd.snapshots().size());
        const auto& s = rd.snapshots()[k++];
        EXPECT_NEAR(std::stod((*it)[1]), s.time, 1e-9);
        EXPECT_EQ(pd->GetNumberOfPoints(), vtkIdType(s.count)) << file;
        EXPECT_EQ(pd->GetNumberOfVerts(), vtkIdType(s.count)) << file;
        for (const auto* f : hopper::snapshot_fields()) {
            if (f->name == "position") continue;
            auto* a = pd->GetPointData()->GetArray(std::string(f->name).c_str());
            ASSERT_NE(a, nullptr) << f->name;
            EXPECT_EQ(a->GetNumberOfComponents(), f->components) << f->name;
            EXPECT_EQ(a->GetNumberOfTuples(), vtkIdType(s.count)) << f->name;
        }
        // The values equal the run file's.
        std::vector<float> v;
        ASSERT_TRUE(rd.read(s, "velocity", v, err)) << err;
        auto* va = pd->GetPointData()->GetArray("velocity");
        for (vtkIdType i = 0; i < pd->GetNumberOfPoints(); i += 97)
            for (int c = 0; c < 3; ++c) EXPECT_EQ(float(va->GetComponent(i, c)), v[std::size_t(3 * i + c)]);
        std::vector<float> x;
        ASSERT_TRUE(rd.read(s, "position", x, err));
        double p[3];
        pd->GetPoint(pd->GetNumberOfPoints() / 2, p);
        EXPECT_EQ(float(p[2]), x[std::size_t(3 * (pd->GetNumberOfPoints() / 2) + 2)]);
    }
    EXPECT_EQ(k, rd.snapshots().size());
    EXPECT_EQ(walls, k);
    // The XDMF sidecar: a temporal collection whose every DataItem names a dataset of run.h5
    // with the dimensions it declares.
    const std::string x = slurp(dir / "run.xdmf");
    EXPECT_NE(x.find("CollectionType=\"Temporal\""), std::string::npos);
    std::regex item("<DataItem Dimensions=\"(\\d+)( 3)?\" NumberType=\"(\\w+)\" Precision=\"4\" Format=\"HDF\">run.h5:(/snapshots/(\\d+))/(\\w+)</DataItem>");
    std::size_t items = 0;
    for (auto it = std::sregex_iterator(x.begin(), x.end(), item); it != std::sregex_iterator(); ++it) {
        ++items;
        const std::size_t n = std::stoul((*it)[1]);
        const std::string group = (*it)[4], field = (*it)[6];
        const auto* f = hopper::find_field(field);
        ASSERT_NE(f, nullptr) << field;
        EXPECT_EQ((*it)[2].matched ? 3 : 1, f->components) << field;
        hopper::io::SnapshotInfo s;
        s.group = group;
        s.count = n;  // (the reader checks a dataset's length against its snapshot's count)
        if (f->store == hopper::FieldStore::u32) {
            std::vector<std::uint32_t> ids;
            ASSERT_TRUE(rd.read_ids(s, ids, err)) << err;
            EXPECT_EQ(ids.size(), n);
            EXPECT_EQ(std::string((*it)[3]), "UInt");
        } else {
            std::vector<float> v;
            ASSERT_TRUE(rd.read(s, field, v, err)) << err;
            EXPECT_EQ(v.size(), n * std::size_t(f->components)) << group << "/" << field;
        }
    }
    std::size_t nonempty = 0;
    for (const auto& s : rd.snapshots()) nonempty += s.count > 0;
    EXPECT_EQ(items, nonempty * hopper::snapshot_fields().size());
    // h5py reads the run file (python3-h5py, installed by scripts/setup).
    const std::string py = "/usr/bin/python3 -c \"import h5py; f = h5py.File('" + (dir / "run.h5").string() +
                           "', 'r'); s = f['snapshots']; k = sorted(s)[-1]; "
                           "assert f.attrs['format'] == b'hopperdem-run'; "
                           "assert s[k]['position'].shape == (s[k].attrs['count'], 3); "
                           "assert s[k]['velocity'].compression == 'gzip'; "
                           "assert len(f['discharge/mass_kg']) > 0; print(len(s))\"";
    std::string pyout;
    {
        const auto log = dir / "h5py.log";
        const int rc = std::system((py + " > " + log.string() + " 2>&1").c_str());
        pyout = slurp(log);
        EXPECT_EQ(WEXITSTATUS(rc), 0) << pyout;
    }
    EXPECT_EQ(std::stoul(pyout.empty() ? "0" : pyout), rd.snapshots().size()) << pyout;
    // analyze: bad input exits 2 with the fix named.
    EXPECT_EQ(run_cli("analyze /no/such/run", &out), 2);
    EXPECT_NE(out.find("no run file"), std::string::npos) << out;
    // Output sizes are reported.
    const std::string summary = slurp(dir / "summary.json");
    EXPECT_NE(summary.find("\"run_h5_bytes\""), std::string::npos);
    EXPECT_NE(summary.find("\"total_bytes\""), std::string::npos);
    fs::remove_all(dir);
}

TEST(Analysis, SolidBodyRotationPlusDownwardFlow) {
    // Particles in a cylinder (r < 0.1 m, 0.01 < z < 0.2 m): v = Omega x (x, y, z) + (0, 0, -U),
    // w = a e_r + b e_z, collision force = c0 + c1 r, and a uniform +-delta per snapshot.
    const double Omega = 2.0, U = 0.3, a = 1.5, b = -0.7, c0 = 0.2, c1 = 3.0, delta = 0.01, d = 0.004;
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<Vec3> xs;
    for (int i = 0; i < 20000; ++i) {  // uniform over the cylinder's volume
        const double r = 0.1 * std::sqrt(u(rng)), ph = 2 * hopper::kPi * u(rng);
        xs.emplace_back(r * std::cos(ph), r * std::sin(ph), 0.01 + 0.19 * u(rng));
    }
    std::vector<hopper::io::SnapshotFrame> frames(2);
    double expect_angle = 0;
    for (int s = 0; s < 2; ++s) {
        auto& fr = frames[std::size_t(s)];
        fr.count = xs.size();
        fr.time_since_open = 0.1 * (s + 1);
        fr.phase = "discharging";
        for (const auto* f : hopper::snapshot_fields()) {
            hopper::io::SnapshotFrame::Column c;
            c.field = f;
            for (const auto& x : xs) {
                const double r = std::hypot(x.x(), x.y());
                const Vec3 er = r > 0 ? Vec3(x.x() / r, x.y() / r, 0) : Vec3::UnitX();
                const Vec3 v = Omega * Vec3(-x.y(), x.x(), 0) + Vec3(0, 0, -U);
                const Vec3 w = a * er + b * Vec3::UnitZ();
                if (f->name == "position") for (int k = 0; k < 3; ++k) c.values.push_back(float(x[k]));
                if (f->name == "velocity") for (int k = 0; k < 3; ++k) c.values.push_back(float(v[k]));
                if (f->name == "angular_velocity") for (int k = 0; k < 3; ++k) c.values.push_back(float(w[k]));
                if (f->name == "diameter") c.values.push_back(float(d));
                if (f->name == "collision_force") c.values.push_back(float(c0 + c1 * r + (s == 0 ? delta : -delta)));
                if (f->name == "id") c.ids.push_back(0);
                if (s == 0 && f->name == "position") expect_angle += std::atan(Omega * r / U);
            }
            fr.columns.push_back(std::move(c));
        }
    }
    expect_angle *= 180.0 / hopper::kPi / double(xs.size());  // equal masses: the plain mean
    hopper::io::AnalysisSpec spec;
    spec.bin = 0.02;
    spec.z_profile = 0.1;
    spec.slab = 0.04;
    const auto r = hopper::io::analyze_frames(frames, spec, 1.0);
    EXPECT_EQ(r.snapshots, 2u);
    ASSERT_EQ(r.nr, 5);
    ASSERT_EQ(r.nz, 10);
    for (const auto& bin : r.map) {
        if (!bin.samples) continue;
        EXPECT_TRUE(bin.occupied);
        EXPECT_NEAR(bin.vr, 0.0, 1e-6);       // no radial flow: the rotation is azimuthal
        EXPECT_NEAR(bin.vz, -U, 1e-6);
        EXPECT_NEAR(bin.wr, a, 1e-5);
        EXPECT_NEAR(bin.wz, b, 1e-5);
    }
    EXPECT_NEAR(r.angle_map_deg, 0.0, 1e-4);  // the binned (v_r, v_z) vectors point straight down
    EXPECT_NEAR(r.angle_particles_deg, expect_angle, 1e-3);  // each particle's velocity: atan(Omega r / U)
    EXPECT_GT(r.angle_particles_deg, 10.0);
    EXPECT_NEAR(r.vr, 0.0, 1e-6);
    EXPECT_NEAR(r.abs_wr, a, 1e-5);
    EXPECT_NEAR(r.abs_wz, -b, 1e-5);
    EXPECT_NEAR(r.n_abs_wr, a, 1e-5);  // by number: the same here (equal sizes)
    EXPECT_NEAR(r.n_abs_vr, 0.0, 1e-6);
    ASSERT_EQ(r.series.size(), 2u);
    EXPECT_NEAR(r.series[0].abs_wz, -b, 1e-5);
    // The force profile: c0 + c1 r averaged over each radial bin, its fluctuation the standard
    // deviation of (m + delta, m - delta): delta sqrt(2).
    ASSERT_EQ(r.profile_r.size(), 5u);
    for (std::size_t k = 0; k < r.profile_r.size(); ++k) {
        // The mean of c0 + c1 r over the particles of that radial bin within the slab.
        double sum = 0, n = 0;
        for (const auto& x : xs) {
            const double rr = std::hypot(x.x(), x.y());
            if (std::abs(x.z() - spec.z_profile) > 0.5 * spec.slab || std::size_t(rr / spec.bin) != k) continue;
            sum += c0 + c1 * rr;
            n += 1;
        }
        ASSERT_GT(n, 50);
        EXPECT_NEAR(r.profile_mean[k], sum / n, 1e-5) << k;  // float storage of the forces
        EXPECT_NEAR(r.profile_std[k], delta * std::sqrt(2.0), 1e-5) << k;
    }
    EXPECT_NEAR(r.profile_fluctuation, delta * std::sqrt(2.0), 1e-5);
    EXPECT_NEAR(r.slab_mean_std, delta * std::sqrt(2.0), 1e-5);
    double total = 0;
    for (double f : r.hist_fraction) total += f;
    EXPECT_NEAR(total, 1.0, 1e-9);
}

// The run object (hopper/run.h): a plain scene and the hopper scenario driven through one
// interface; the hopper's checkpoint entries by name, and a checkpoint lacking one refused.
TEST(Io, RunInterfaceDrivesPlainAndHopperScenes) {
    auto loaded = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/two-spheres.toml");
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
    const auto& scene = std::get<hopper::Scene>(loaded);
    auto made = hopper::make_run(scene, 1);
    ASSERT_TRUE(std::holds_alternative<hopper::RunSetup>(made));
    hopper::Run& plain = *std::get<hopper::RunSetup>(made).run;
    EXPECT_EQ(plain.hopper(), nullptr);
    EXPECT_EQ(plain.phase(), hopper::RunPhase::running);
    EXPECT_EQ(plain.end_step(), std::uint64_t(std::llround(scene.end_time / plain.sim().model().dt)));
    while (!plain.finished()) ASSERT_EQ(plain.advance(), hopper::StepStatus::ok);
    EXPECT_EQ(plain.sim().steps(), plain.end_step());
    EXPECT_EQ(plain.phase(), hopper::RunPhase::done);
    EXPECT_STREQ(plain.phase_name(), "done");
    hopper::Archive par;
    plain.save(par);
    auto made2 = hopper::make_run(scene, 1);
    hopper::Run& plain2 = *std::get<hopper::RunSetup>(made2).run;
    ASSERT_EQ(plain2.load(par), "");
    EXPECT_EQ(plain2.sim().state_hash(), plain.sim().state_hash());

    // The hopper: no end time (it runs until its discharge is done).
    auto a = make();
    hopper::Run& run = *a.run;
    ASSERT_NE(run.hopper(), nullptr);
    EXPECT_FALSE(run.has_end_time());
    EXPECT_EQ(run.phase(), hopper::RunPhase::filling);
    for (int s = 0; s < 200; ++s) ASSERT_EQ(run.advance(), hopper::StepStatus::ok);
    hopper::Archive ar;
    run.save(ar);
    for (const char* name : {"hopper/phase", "hopper/top_m", "hopper/fill/left", "hopper/settled/time_s", "hopper/psd_filled/d32_m",
                             "hopper/discharge/mass_out_kg", "hopper/outlet/closed", "hopper/series/t"})
        EXPECT_NE(ar.find(name), nullptr) << name;
    EXPECT_EQ(ar.find("hopper/reals"), nullptr);
    EXPECT_EQ(ar.find("hopper/counts"), nullptr);
    // A checkpoint lacking an entry is refused, naming it, and leaves the run as it was.
    auto b = make();
    hopper::Archive partial = ar;
    partial.entries().erase("hopper/fill/left");
    const std::string err = b.run->load(partial);
    EXPECT_NE(err.find("hopper/fill/left"), std::string::npos) << err;
    EXPECT_EQ(b.sim().steps(), 0u);
    ASSERT_EQ(b.run->load(ar), "");
    EXPECT_EQ(b.sim().state_hash(), run.sim().state_hash());
    for (int s = 0; s < 100; ++s) {
        ASSERT_EQ(run.advance(), hopper::StepStatus::ok);
        ASSERT_EQ(b.run->advance(), hopper::StepStatus::ok);
    }
    EXPECT_EQ(b.sim().state_hash(), run.sim().state_hash());
}
