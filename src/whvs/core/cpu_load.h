// How busy other processes keep this machine's CPUs: the cores they used on average between two
// samples, from the kernel's counters (/proc/stat for all processes, /proc/self/stat for this
// one, all its threads). Used to pick a parallel layout that a busy CPU does not stall
// (stereo/whvs_estimator.h, parallel "auto").
#pragma once

#include <chrono>
#include <string>

namespace whvs {

class OtherCpuLoad {
 public:
  OtherCpuLoad();  // the first sample
  // Cores other processes used on average since the previous sample (or construction); -1
  // when the counters cannot be read (no /proc) or under 50 ms have passed.
  double Sample();

  // Busy clock ticks of the "cpu" summary line of /proc/stat (user, nice, system, irq,
  // softirq, steal; not idle or iowait); -1 when the line is not one.
  static long long BusyTicks(const std::string& proc_stat_cpu_line);
  // utime + stime of a /proc/PID/stat text (fields 14 and 15, after the command's closing
  // parenthesis, which may itself hold spaces and parentheses); -1 when malformed.
  static long long ProcessTicks(const std::string& proc_pid_stat);
  // The cores others used from two readings: (busy delta - own delta) / ticks_per_second /
  // seconds, at least 0.
  static double OtherCores(long long busy0, long long own0, long long busy1, long long own1, double ticks_per_second,
                           double seconds);

 private:
  bool Read(long long* busy, long long* own) const;
  long long busy_ = -1, own_ = -1;
  std::chrono::steady_clock::time_point time_;
};

}  // namespace whvs
