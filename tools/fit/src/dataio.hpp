// Loading of the dyno measurements (shared/data) into SI traces.
//
// Two formats (see shared/data/README.md):
//  - sine dyno tests: 4 whitespace-separated columns t [s], x [mm], xdot [mm/s], F [N]; the coil
//    current and the test's amplitude/frequency are encoded in the file name (25mm0x5Hz1A).
//  - NEES white-noise CSV: header line, columns t, A, D [cm], Y [V], fs, V [cm/s], F [N], each
//    line ending with a trailing comma.
// Every malformed line (non-numeric field, wrong column count, non-finite value, time not
// strictly increasing) throws DataError whose what() is "FILE:LINE: reason".
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace mrobs_fit {

struct DataError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// One measured test, SI units.
struct Trace {
  std::string name;          // file name without directory, e.g. "25mm0x5Hz1A.txt"
  std::string path;          // as opened
  std::vector<double> t_s;   // strictly increasing
  std::vector<double> x_m;   // damper displacement
  std::vector<double> v_mps; // damper velocity
  std::vector<double> F_N;   // measured force
  std::vector<double> cmd;   // coil current [A] (sine) or command voltage [V] (NEES)
  bool constant_cmd = true;  // sine tests: current constant over the test
  double amplitude_m = 0.0;  // from the file name (sine tests), 0 otherwise
  double freq_Hz = 0.0;      // from the file name (sine tests), 0 otherwise
  double current_A = 0.0;    // from the file name (sine tests)
  bool velocity_recentred = false;  // xdot column was a backward difference, re-centred
};

// Parse "25mm0x5Hz1A" style names: amplitude [mm], frequency [Hz], current [A] with 'x' as
// decimal point. Returns false when the name does not follow the convention.
bool parse_sine_name(const std::string& stem, double* amp_mm, double* freq_Hz, double* cur_A);

// Sine test file. Throws DataError on any malformed line or name.
Trace load_sine(const std::string& path);

// NEES white-noise CSV. Throws DataError on any malformed line.
Trace load_nees(const std::string& path);

// Write a trace in the sine-file format (t s, x mm, xdot mm/s, F N), used by `synth`.
void write_sine(const std::string& path, const Trace& tr);

// Keep every k-th sample (k >= 1).
Trace decimate(const Trace& tr, int k);

}  // namespace mrobs_fit
