// A checkpoint in memory: named arrays of plain numbers and texts, with no file format. The
// engine fills and reads it (Simulation::save/load, HopperRun::save/load); engine_io writes
// it to and reads it from an HDF5 file (hopper/io/h5.h), one dataset per entry. Values keep
// their bits: doubles stay doubles.
#pragma once

#include "hopper/types.h"

#include <cstring>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace hopper {

class Archive {
public:
    enum class Type : std::uint8_t { f64, u64, i64, u32, u16, u8, text };
    struct Entry {
        Type type = Type::f64;
        std::size_t rows = 0;      ///< first dimension
        std::size_t cols = 1;      ///< second dimension (3 for Vec3 arrays)
        std::vector<unsigned char> bytes;
    };

    static std::size_t type_size(Type t) {
        switch (t) {
            case Type::f64: case Type::u64: case Type::i64: return 8;
            case Type::u32: return 4;
            case Type::u16: return 2;
            case Type::u8: case Type::text: return 1;
        }
        return 1;
    }

    void put_raw(const std::string& name, Type t, std::size_t rows, std::size_t cols, const void* data) {
        Entry e;
        e.type = t;
        e.rows = rows;
        e.cols = cols;
        e.bytes.resize(rows * cols * type_size(t));
        if (!e.bytes.empty()) std::memcpy(e.bytes.data(), data, e.bytes.size());
        entries_[name] = std::move(e);
    }
    void put(const std::string& n, const std::vector<double>& v) { put_raw(n, Type::f64, v.size(), 1, v.data()); }
    void put(const std::string& n, const std::vector<std::uint64_t>& v) { put_raw(n, Type::u64, v.size(), 1, v.data()); }
    void put(const std::string& n, const std::vector<std::uint32_t>& v) { put_raw(n, Type::u32, v.size(), 1, v.data()); }
    void put(const std::string& n, const std::vector<std::uint16_t>& v) { put_raw(n, Type::u16, v.size(), 1, v.data()); }
    void put(const std::string& n, const std::vector<std::uint8_t>& v) { put_raw(n, Type::u8, v.size(), 1, v.data()); }
    void put(const std::string& n, const std::vector<Vec3>& v) {
        static_assert(sizeof(Vec3) == 3 * sizeof(double));
        put_raw(n, Type::f64, v.size(), 3, v.data());
    }
    void put(const std::string& n, double x) { put_raw(n, Type::f64, 1, 1, &x); }
    void put(const std::string& n, std::uint64_t x) { put_raw(n, Type::u64, 1, 1, &x); }
    void put(const std::string& n, std::int64_t x) { put_raw(n, Type::i64, 1, 1, &x); }
    void put_text(const std::string& n, const std::string& s) { put_raw(n, Type::text, s.size(), 1, s.data()); }

    const Entry* find(const std::string& n) const {
        auto it = entries_.find(n);
        return it == entries_.end() ? nullptr : &it->second;
    }
    const std::map<std::string, Entry>& entries() const { return entries_; }
    std::map<std::string, Entry>& entries() { return entries_; }

    /// Reads an array back; false (and a message in error()) when missing or of another type.
    template <class T>
    bool get(const std::string& n, std::vector<T>& out, Type t, std::size_t cols = 1) const {
        const Entry* e = find(n);
        if (!e) return fail("missing entry '" + n + "'");
        if (e->type != t || e->cols != cols) return fail("entry '" + n + "' has another type or shape");
        out.resize(e->rows * e->cols * type_size(t) / sizeof(T));
        if (!e->bytes.empty()) std::memcpy(static_cast<void*>(out.data()), e->bytes.data(), e->bytes.size());
        return true;
    }
    bool get(const std::string& n, std::vector<double>& v) const { return get(n, v, Type::f64); }
    bool get(const std::string& n, std::vector<std::uint64_t>& v) const { return get(n, v, Type::u64); }
    bool get(const std::string& n, std::vector<std::uint32_t>& v) const { return get(n, v, Type::u32); }
    bool get(const std::string& n, std::vector<std::uint16_t>& v) const { return get(n, v, Type::u16); }
    bool get(const std::string& n, std::vector<std::uint8_t>& v) const { return get(n, v, Type::u8); }
    bool get(const std::string& n, std::vector<Vec3>& v) const { return get(n, v, Type::f64, 3); }
    template <class T>
    bool get_scalar(const std::string& n, T& x) const {
        std::vector<T> v;
        const Type t = std::is_same_v<T, double> ? Type::f64 : std::is_same_v<T, std::int64_t> ? Type::i64 : Type::u64;
        if (!get(n, v, t)) return false;
        if (v.size() != 1) return fail("entry '" + n + "' is not a scalar");
        x = v[0];
        return true;
    }
    bool get_text(const std::string& n, std::string& s) const {
        const Entry* e = find(n);
        if (!e || e->type != Type::text) return fail("missing text entry '" + n + "'");
        s.assign(reinterpret_cast<const char*>(e->bytes.data()), e->bytes.size());
        return true;
    }
    const std::string& error() const { return error_; }
    std::size_t bytes() const {
        std::size_t b = 0;
        for (const auto& [k, e] : entries_) b += e.bytes.size();
        return b;
    }

private:
    bool fail(const std::string& m) const { error_ = m; return false; }
    std::map<std::string, Entry> entries_;
    mutable std::string error_;
};

}  // namespace hopper
