// Progress reporting for long work: "label: done/total, rate, ETA" on stderr.
// Redraws in place when stderr is a terminal; otherwise prints a line every ~10% and at
// least every `min_interval_s` (default 60 s: a batch job's log of a week-long record).
// Items marked Skip() (e.g. frames finished by an earlier, interrupted run) count as done but
// not in the rate or the ETA.
// Silent when the log level is above kInfo (--quiet).
#pragma once

#include <chrono>
#include <string>

namespace whvs {

class Progress {
 public:
  Progress(std::string label, long total, std::string unit = "frames");
  // Marks `n` more items done and redraws if due.
  void Advance(long n = 1);
  // Marks `n` items done that took no time here (resumed work): not in the rate.
  void Skip(long n);
  // Counts the time from `start` (e.g. the start of a run whose setup already computed part of
  // the items) instead of from construction: the rate, the ETA and the final line's total.
  void StartedAt(std::chrono::steady_clock::time_point start) { start_ = start; }
  // Non-terminal output: also print when this many seconds passed since the last line.
  void SetMinInterval(double seconds) { min_interval_s_ = seconds; }
  // Items per second over the items done here (excluding Skip()), and the remaining time.
  double Rate() const;
  double EtaSeconds() const;
  // Prints the final line (total time and mean rate).
  void Finish();
  double ElapsedSeconds() const;
  long done() const { return done_; }

 private:
  void Print(bool final_line);
  std::string label_, unit_;
  long total_ = 0, done_ = 0, skipped_ = 0;
  double min_interval_s_ = 60;
  int last_decile_ = -1;
  bool tty_ = false, enabled_ = true, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace whvs
