// Reference agreement: the C core's outputs stored in the golden traces (bit-checked against the
// live core by the golden tests) against the Eigen double-precision reference, |dv| <= 1e-4 m/s at
// every sample. Also a self-test of the reference's Bouc-Wen Jacobian (finite differences) and
// memberships (partition of unity, vertex order).
//
// usage: mrobs_reference_check selftest
//        mrobs_reference_check [--table FILE.bin] TRACE...   (TRACE: path without .in/.exp)
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "reference_observer.hpp"
#include "golden_trace.h"

#ifdef MROBS_HAVE_DEFAULT_GAINS
#include "mrobs_gains_default.h"
#endif

namespace {

constexpr double kTolerance = 1e-4; // m/s: float32 core vs double reference (issue 4)

int selftest()
{
    int fails = 0;
    const mrobs_ref::BoucWen bw{150.0, 75.0, 75.0};
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(-1.0, 1.0);
    double worst = 0.0;
    for (int k = 0; k < 10000; ++k) {
        const double v = U(rng), z = U(rng);
        if (std::abs(v) < 1e-3 || std::abs(z) < 1e-3) {
            continue; // |.| kinks
        }
        const double e = 1e-6;
        const double ndv = (bw.g(v + e, z) - bw.g(v - e, z)) / (2 * e);
        const double ndz = (bw.g(v, z + e) - bw.g(v, z - e)) / (2 * e);
        worst = std::max({worst, std::abs(ndv - bw.dg_dv(v, z)), std::abs(ndz - bw.dg_dz(v, z))});
    }
    if (worst > 1e-6) {
        std::printf("selftest: FAIL Bouc-Wen Jacobian vs central differences: %.3g\n", worst);
        ++fails;
    }
    // implicit Euler solve (form 2): residual of z+ = z + Ts g(v, z+) at random points, over a
    // mild and a very stiff law (gamma Ts |v| z_max ~ 1e3); |residual| <= 1e-12 relative to |z|+|Ts A v|
    {
        const mrobs_ref::BoucWen laws[2] = {{1.0, 5.0e4, 6.0e4}, {1.0, -1.39e9, 1.42e9}};
        const double zmax[2] = {3.0e-3, 2.0e-4};
        double worst_res = 0.0;
        for (int l = 0; l < 2; ++l) {
            for (int k = 0; k < 20000; ++k) {
                const double v = 2.5 * U(rng), z = zmax[l] * U(rng), Ts = 1e-3;
                const double w = laws[l].implicit_euler(v, z, Ts);
                const double res = std::abs(w - z - Ts * laws[l].g(v, w)) / (std::abs(z) + Ts * std::abs(v) + 1e-30);
                worst_res = std::max(worst_res, res);
            }
        }
        if (!(worst_res <= 1e-12)) {
            std::printf("selftest: FAIL implicit Euler residual %.3g\n", worst_res);
            ++fails;
        }
    }
    // memberships on a table-shaped sector box: corners are one-hot at the documented vertex
    mrobs_gain_table_t t{};
    t.n_states = 3;
    t.Ts_s = 1e-3f;
    t.m_s_kg = 400.0f;
    t.current_max_A = 1.0f;
    const float lo[3] = {0.0f, -66.0f, -720.0f}, hi[3] = {1.0f, 150.0f, 0.0f};
    for (int p = 0; p < 3; ++p) {
        t.premise_min[p] = lo[p];
        t.premise_max[p] = hi[p];
    }
    const mrobs_ref::Observer obs(t);
    for (int j = 0; j < 8; ++j) {
        mrobs_ref::Vec3 th;
        for (int p = 0; p < 3; ++p) {
            th(p) = ((j >> p) & 1) ? hi[p] : lo[p];
        }
        const mrobs_ref::Vec8 h = obs.memberships(th);
        if (std::abs(h(j) - 1.0) > 1e-15 || std::abs(h.sum() - 1.0) > 1e-15) {
            std::printf("selftest: FAIL vertex %d corner memberships\n", j);
            ++fails;
        }
    }
    for (int k = 0; k < 1000; ++k) {
        mrobs_ref::Vec3 th;
        for (int p = 0; p < 3; ++p) {
            th(p) = lo[p] + (hi[p] - lo[p]) * 0.5 * (U(rng) + 1.0);
        }
        const mrobs_ref::Vec8 h = obs.memberships(th);
        if (std::abs(h.sum() - 1.0) > 1e-12 || h.minCoeff() < 0.0) {
            std::printf("selftest: FAIL partition of unity\n");
            ++fails;
            break;
        }
        // the blend reproduces the premises (linear interpolation of the corner values)
        for (int p = 0; p < 3; ++p) {
            double interp = 0.0;
            for (int j = 0; j < 8; ++j) {
                interp += h(j) * (((j >> p) & 1) ? hi[p] : lo[p]);
            }
            if (std::abs(interp - th(p)) > 1e-9 * (1.0 + std::abs(th(p)))) {
                std::printf("selftest: FAIL memberships do not interpolate premise %d\n", p);
                ++fails;
                k = 1000;
                break;
            }
        }
    }
    std::printf("selftest: %s (Jacobian max |err| %.2g)\n", fails ? "FAIL" : "PASS", worst);
    return fails ? 1 : 0;
}

struct Header {
    char magic[8];
    uint32_t n_samples, n_channels;
    float Ts_s;
    uint32_t word[3];
};
static_assert(sizeof(Header) == 32, "golden header layout");

// Reads <name>.in and <name>.exp (test/golden/golden_trace.h) with its own reader.
bool read_file(const std::string &path, const char *magic, uint32_t channels, Header &h, std::vector<float> &data)
{
    std::ifstream f(path, std::ios::binary);
    if (!f.read(reinterpret_cast<char *>(&h), sizeof h) || std::memcmp(h.magic, magic, 8) != 0 ||
        h.n_channels != channels) {
        return false;
    }
    data.resize(static_cast<size_t>(h.n_samples) * channels);
    return static_cast<bool>(f.read(reinterpret_cast<char *>(data.data()), static_cast<std::streamsize>(data.size() * 4)));
}

int agree(const mrobs_gain_table_t &table, const std::string &name)
{
    const std::string base = name.substr(name.find_last_of('/') == std::string::npos ? 0 : name.find_last_of('/') + 1);
    // <base>-faults: <base>.in with golden_faults() applied (test/golden/golden_trace.h)
    const std::string sfx = "-faults";
    const bool faults = name.size() > sfx.size() && name.compare(name.size() - sfx.size(), sfx.size(), sfx) == 0;
    const std::string in_name = faults ? name.substr(0, name.size() - sfx.size()) : name;
    Header hi{}, he{};
    std::vector<float> in, ex;
    if (!read_file(in_name + ".in", "MRGI0001", 4, hi, in) || !read_file(name + ".exp", "MRGE0001", 1, he, ex) ||
        hi.n_samples != he.n_samples) {
        std::printf("reference %s: FAIL cannot read %s.in / %s.exp\n", base.c_str(), name.c_str(), name.c_str());
        return 1;
    }
    if (he.word[0] != table.crc32) {
        std::printf("reference %s: FAIL trace made with gains 0x%08X, table is 0x%08X (regenerate goldens)\n",
                    base.c_str(), he.word[0], table.crc32);
        return 1;
    }
    mrobs_ref::Observer ref(table);
    double maxdv = 0.0, se_ref = 0.0, sv = 0.0;
    uint32_t at = 0;
    const uint32_t skip = static_cast<uint32_t>(std::lround(1.0 / hi.Ts_s));
    for (uint32_t k = 0; k < hi.n_samples; ++k) {
        const float *r = &in[static_cast<size_t>(k) * 4];
        golden_row_t row{r[0], r[1], r[2], r[3]};
        if (faults) {
            golden_faults(k, &row);
        }
        const mrobs_ref::Output o = ref.step(row.accel_sprung_mps2, row.accel_unsprung_mps2, row.current_cmd_A);
        const double dv = std::abs(o.x(1) - double(ex[k]));
        if (dv > maxdv) {
            maxdv = dv;
            at = k;
        }
        if (k >= skip) {
            se_ref += (o.x(1) - r[3]) * (o.x(1) - r[3]);
            sv += double(r[3]) * r[3];
        }
    }
    const bool pass = maxdv <= kTolerance;
    std::printf("reference %s: %s max |v_core - v_ref| %.3g m/s at sample %u (limit %.0e); reference NRMSE %.3f %%; "
                "start-up bias estimate %.5f m/s^2 %s\n",
                base.c_str(), pass ? "PASS" : "FAIL", maxdv, at, kTolerance, 100.0 * std::sqrt(se_ref / sv),
                ref.bias_estimate_mps2(), ref.bias_estimate_applied() ? "applied" : "not applied");
    return pass ? 0 : 1;
}

} // namespace

int main(int argc, char **argv)
{
    if (argc == 2 && std::string(argv[1]) == "selftest") {
        return selftest();
    }
    const mrobs_gain_table_t *table = nullptr;
#ifdef MROBS_HAVE_DEFAULT_GAINS
    table = &mrobs_gains_default;
#endif
    static mrobs_gain_table_t loaded;
    int fails = 0, n = 0;
    for (int i = 1; i < argc; ++i) {
        if (std::string(argv[i]) == "--table" && i + 1 < argc) {
            std::ifstream f(argv[++i], std::ios::binary);
            if (!f.read(reinterpret_cast<char *>(&loaded), sizeof loaded)) {
                std::printf("mrobs_reference_check: cannot read %s\n", argv[i]);
                return 2;
            }
            table = &loaded;
            continue;
        }
        if (table == nullptr) {
            std::printf("mrobs_reference_check: no gain table (gains/default not built; use --table)\n");
            return 2;
        }
        fails += agree(*table, argv[i]);
        ++n;
    }
    if (n == 0) {
        std::printf("usage: mrobs_reference_check selftest | [--table FILE.bin] TRACE...\n");
        return 2;
    }
    return fails ? 1 : 0;
}
