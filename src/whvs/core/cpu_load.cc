#include "whvs/core/cpu_load.h"

#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <vector>

namespace whvs {

long long OtherCpuLoad::BusyTicks(const std::string& line) {
  std::istringstream in(line);
  std::string name;
  in >> name;
  if (name != "cpu") return -1;
  std::vector<long long> v;
  for (long long x; v.size() < 8 && in >> x;) v.push_back(x);
  if (v.size() < 8) return -1;
  // user nice system idle iowait irq softirq steal
  return v[0] + v[1] + v[2] + v[5] + v[6] + v[7];
}

long long OtherCpuLoad::ProcessTicks(const std::string& stat) {
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return -1;
  std::istringstream in(stat.substr(close + 1));
  // fields 3 .. 15 follow the command: state ppid pgrp sid tty_nr tpgid flags minflt
  // cminflt majflt cmajflt utime stime
  std::string f[13];
  for (auto& x : f)
    if (!(in >> x)) return -1;
  try {
    return std::stoll(f[11]) + std::stoll(f[12]);
  } catch (...) {
    return -1;
  }
}

double OtherCpuLoad::OtherCores(long long busy0, long long own0, long long busy1, long long own1,
                                double ticks_per_second, double seconds) {
  if (busy0 < 0 || own0 < 0 || busy1 < 0 || own1 < 0 || ticks_per_second <= 0 || seconds <= 0) return -1;
  const double others = static_cast<double>((busy1 - busy0) - (own1 - own0));
  return std::max(0.0, others / ticks_per_second / seconds);
}

bool OtherCpuLoad::Read(long long* busy, long long* own) const {
  std::ifstream s("/proc/stat"), p("/proc/self/stat");
  std::string line, self;
  if (!s || !p || !std::getline(s, line) || !std::getline(p, self)) return false;
  *busy = BusyTicks(line);
  *own = ProcessTicks(self);
  return *busy >= 0 && *own >= 0;
}

OtherCpuLoad::OtherCpuLoad() : time_(std::chrono::steady_clock::now()) {
  if (!Read(&busy_, &own_)) busy_ = own_ = -1;
}

double OtherCpuLoad::Sample() {
  long long busy = -1, own = -1;
  const auto now = std::chrono::steady_clock::now();
  if (!Read(&busy, &own)) return -1;
  const double seconds = std::chrono::duration<double>(now - time_).count();
  if (seconds < 0.05) return -1;  // too short for the counters' 10 ms ticks; keep the old reading
  const double cores = OtherCores(busy_, own_, busy, own, static_cast<double>(sysconf(_SC_CLK_TCK)), seconds);
  busy_ = busy, own_ = own, time_ = now;
  return cores;
}

}  // namespace whvs
