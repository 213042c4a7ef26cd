#include "dataio.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace mrobs_fit {
namespace {

std::string base_name(const std::string& p) {
  const auto k = p.find_last_of('/');
  return k == std::string::npos ? p : p.substr(k + 1);
}

[[noreturn]] void fail(const std::string& path, long line, const std::string& why) {
  throw DataError(path + ":" + std::to_string(line) + ": " + why);
}

// Strict number parse: the whole field must be a finite floating-point number.
bool parse_double(const std::string& s, double* out) {
  if (s.empty()) return false;
  const char* b = s.c_str();
  char* e = nullptr;
  errno = 0;
  const double v = std::strtod(b, &e);
  if (e == b || *e != '\0' || errno == ERANGE || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

// "0x25" -> 0.25; digits with at most one 'x' as decimal point.
bool parse_x_number(const std::string& s, double* out) {
  if (s.empty()) return false;
  std::string t = s;
  int nx = 0;
  for (char& c : t) {
    if (c == 'x') {
      c = '.';
      ++nx;
    } else if (c < '0' || c > '9') {
      return false;
    }
  }
  if (nx > 1 || t.front() == '.' || t.back() == '.') return false;
  return parse_double(t, out);
}

void check_time(const std::string& path, long line, const Trace& tr, double t) {
  if (!tr.t_s.empty() && !(t > tr.t_s.back())) {
    std::ostringstream m;
    m << "time not strictly increasing (t = " << t << " s after " << tr.t_s.back() << " s)";
    fail(path, line, m.str());
  }
}

}  // namespace

bool parse_sine_name(const std::string& stem, double* amp_mm, double* freq_Hz, double* cur_A) {
  const auto mm = stem.find("mm");
  const auto hz = stem.find("Hz");
  if (mm == std::string::npos || hz == std::string::npos || hz < mm) return false;
  if (stem.size() < 2 || stem.back() != 'A') return false;
  const std::string a = stem.substr(0, mm);
  const std::string f = stem.substr(mm + 2, hz - mm - 2);
  const std::string i = stem.substr(hz + 2, stem.size() - hz - 3);
  return parse_x_number(a, amp_mm) && parse_x_number(f, freq_Hz) && parse_x_number(i, cur_A);
}

Trace load_sine(const std::string& path) {
  Trace tr;
  tr.path = path;
  tr.name = base_name(path);
  std::string stem = tr.name;
  if (stem.size() > 4 && stem.substr(stem.size() - 4) == ".txt") stem.resize(stem.size() - 4);
  double amp_mm = 0, f_Hz = 0, i_A = 0;
  if (!parse_sine_name(stem, &amp_mm, &f_Hz, &i_A) || !(f_Hz > 0) || !(amp_mm > 0))
    fail(path, 0, "file name does not encode amplitude/frequency/current like 25mm0x5Hz1A.txt");
  tr.amplitude_m = amp_mm * 1e-3;
  tr.freq_Hz = f_Hz;
  tr.current_A = i_A;
  std::ifstream in(path);
  if (!in) fail(path, 0, "cannot open file");
  std::string line;
  long ln = 0;
  while (std::getline(in, line)) {
    ++ln;
    const std::string s = trim(line);
    if (s.empty()) continue;
    std::istringstream ss(s);
    std::string fld;
    std::vector<std::string> f;
    while (ss >> fld) f.push_back(fld);
    if (f.size() != 4)
      fail(path, ln, "expected 4 columns (t s, x mm, xdot mm/s, F N), got " + std::to_string(f.size()));
    double v[4];
    for (int k = 0; k < 4; ++k)
      if (!parse_double(f[static_cast<size_t>(k)], &v[k]))
        fail(path, ln, "column " + std::to_string(k + 1) + " is not a finite number: '" + f[static_cast<size_t>(k)] + "'");
    check_time(path, ln, tr, v[0]);
    tr.t_s.push_back(v[0]);
    tr.x_m.push_back(v[1] * 1e-3);
    tr.v_mps.push_back(v[2] * 1e-3);
    tr.F_N.push_back(v[3]);
    tr.cmd.push_back(i_A);
  }
  if (tr.t_s.size() < 10) fail(path, ln, "fewer than 10 samples");
  tr.constant_cmd = true;
  // The dyno files' velocity column is the backward difference (x_k - x_(k-1))/dt (it matches
  // to the rounding of the text: relative squared error 1e-16..5e-12), i.e. the mean velocity
  // of the interval before t_k, half a sample late (2.5 ms in the 5 ms files: 4.5 deg at 5 Hz).
  // When that holds, re-centre it on the sample times: v(t_k) = (v_k + v_(k+1))/2, the
  // central difference of x. (An exactly sampled cosine differs from it by more than 1e-6.)
  const size_t N = tr.t_s.size();
  double se = 0.0, sv = 0.0;
  for (size_t k = 1; k < N; ++k) {
    const double bd = (tr.x_m[k] - tr.x_m[k - 1]) / (tr.t_s[k] - tr.t_s[k - 1]);
    se += (tr.v_mps[k] - bd) * (tr.v_mps[k] - bd);
    sv += tr.v_mps[k] * tr.v_mps[k];
  }
  if (sv > 0.0 && se < 1e-8 * sv) {
    for (size_t k = 0; k + 1 < N; ++k) tr.v_mps[k] = 0.5 * (tr.v_mps[k] + tr.v_mps[k + 1]);
    tr.velocity_recentred = true;
  }
  return tr;
}

Trace load_nees(const std::string& path) {
  Trace tr;
  tr.path = path;
  tr.name = base_name(path);
  tr.constant_cmd = false;
  std::ifstream in(path);
  if (!in) fail(path, 0, "cannot open file");
  std::string line;
  long ln = 0;
  bool header = true;
  while (std::getline(in, line)) {
    ++ln;
    std::string s = trim(line);
    if (s.empty()) continue;
    if (header) {
      header = false;
      if (s.find("\"t\"") == 0 || s.find("t,") == 0) continue;  // header line
      fail(path, ln, "expected header line \"t\",\"A\",\"D\",\"Y\",\"fs\",\"V\",\"F\",");
    }
    if (!s.empty() && s.back() == ',') s.pop_back();  // trailing comma of every line
    std::vector<std::string> f;
    std::string cur;
    for (char c : s) {
      if (c == ',') {
        f.push_back(trim(cur));
        cur.clear();
      } else {
        cur.push_back(c);
      }
    }
    f.push_back(trim(cur));
    if (f.size() != 7)
      fail(path, ln, "expected 7 columns (t, A, D cm, Y V, fs, V cm/s, F N), got " + std::to_string(f.size()));
    static const int used[5] = {0, 2, 3, 5, 6};
    static const char* names[7] = {"t", "A", "D", "Y", "fs", "V", "F"};
    double v[7] = {0, 0, 0, 0, 0, 0, 0};
    for (int k : used)
      if (!parse_double(f[static_cast<size_t>(k)], &v[k]))
        fail(path, ln, std::string("column ") + names[k] + " is not a finite number: '" + f[static_cast<size_t>(k)] + "'");
    check_time(path, ln, tr, v[0]);
    tr.t_s.push_back(v[0]);
    tr.x_m.push_back(v[2] * 1e-2);
    tr.cmd.push_back(v[3]);
    tr.v_mps.push_back(v[5] * 1e-2);
    tr.F_N.push_back(v[6]);
  }
  if (tr.t_s.size() < 10) fail(path, ln, "fewer than 10 samples");
  return tr;
}

void write_sine(const std::string& path, const Trace& tr) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw DataError(path + ":0: cannot create file");
  for (size_t k = 0; k < tr.t_s.size(); ++k)
    std::fprintf(f, "%16.7e%16.7e%16.7e%16.7e\n", tr.t_s[k], tr.x_m[k] * 1e3, tr.v_mps[k] * 1e3, tr.F_N[k]);
  std::fclose(f);
}

Trace decimate(const Trace& tr, int k) {
  if (k <= 1) return tr;
  Trace o = tr;
  o.t_s.clear();
  o.x_m.clear();
  o.v_mps.clear();
  o.F_N.clear();
  o.cmd.clear();
  for (size_t j = 0; j < tr.t_s.size(); j += static_cast<size_t>(k)) {
    o.t_s.push_back(tr.t_s[j]);
    o.x_m.push_back(tr.x_m[j]);
    o.v_mps.push_back(tr.v_mps[j]);
    o.F_N.push_back(tr.F_N[j]);
    o.cmd.push_back(tr.cmd[j]);
  }
  return o;
}

}  // namespace mrobs_fit
