#include "hopper/io/frame.h"

#include "hopper/hopper.h"
#include "hopper/simulation.h"

namespace hopper::io {

std::size_t SnapshotFrame::bytes() const {
    std::size_t b = 0;
    for (const auto& c : columns) b += c.values.size() * sizeof(float) + c.ids.size() * sizeof(std::uint32_t);
    return b;
}

void take_frame(const Simulation& sim, const HopperRun* run, SnapshotFrame& out) {
    const auto& p = sim.particles();
    out.time = sim.time();
    out.step = sim.steps();
    out.count = p.size();
    out.phase = run ? run->phase_name() : "run";
    out.time_since_open = run ? run->time_since_open() : 0.0;
    out.discharged_mass = run ? run->results().mass_discharged : 0.0;
    const auto fields = snapshot_fields();
    out.columns.resize(fields.size());
    for (std::size_t k = 0; k < fields.size(); ++k) {
        auto& c = out.columns[k];
        c.field = fields[k];
        if (c.field->store == FieldStore::u32) {
            c.ids = p.*(c.field->u32);
            c.values.clear();
        } else {
            extract_field(*c.field, p, c.values);
            c.ids.clear();
        }
    }
}

}  // namespace hopper::io
