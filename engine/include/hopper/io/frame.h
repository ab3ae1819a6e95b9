// A snapshot of the particle fields of the registry (hopper/fields.h), copied out of the
// simulation between steps so that a writer thread can store it while the engine steps on.
// The HDF5 run file and the VTK files are written from the same frames.
#pragma once

#include "hopper/fields.h"

#include <cstdint>
#include <string>
#include <vector>

namespace hopper {
class Simulation;
class HopperRun;
}  // namespace hopper

namespace hopper::io {

struct SnapshotFrame {
    std::size_t index = 0;          ///< 0, 1, 2, ... in the run
    double time = 0;                ///< simulated time (unit: s)
    std::uint64_t step = 0;
    std::string phase;              ///< "filling", "discharging", "done"; "run" for plain scenes
    double time_since_open = 0;     ///< (unit: s); 0 before the outlet opens
    double discharged_mass = 0;     ///< (unit: kg)
    std::size_t count = 0;          ///< particles
    struct Column {
        const ParticleField* field = nullptr;
        std::vector<float> values;        ///< count * components, particle-major (float fields)
        std::vector<std::uint32_t> ids;   ///< for u32 fields (id), exact
    };
    std::vector<Column> columns;    ///< the snapshot fields, in registry order (position first)

    const Column* column(std::string_view name) const {
        for (const auto& c : columns)
            if (c.field->name == name) return &c;
        return nullptr;
    }
    std::size_t bytes() const;
};

/// Copies every snapshot field of the registry (the copy is all the engine waits for).
void take_frame(const Simulation& sim, const HopperRun* run, SnapshotFrame& out);

}  // namespace hopper::io
