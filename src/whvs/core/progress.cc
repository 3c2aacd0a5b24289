#include "whvs/core/progress.h"

#include <unistd.h>

#include <cstdio>

#include "whvs/core/logging.h"

namespace whvs {

Progress::Progress(std::string label, long total, std::string unit)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total) {
  tty_ = isatty(fileno(stderr));
  enabled_ = GetLogLevel() <= LogLevel::kInfo;
  start_ = last_draw_ = std::chrono::steady_clock::now();
}

double Progress::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Skip(long n) {
  done_ += n;
  skipped_ += n;
}

double Progress::Rate() const {
  const double t = ElapsedSeconds();
  return t > 0 ? (done_ - skipped_) / t : 0.0;
}

double Progress::EtaSeconds() const {
  const double rate = Rate();
  return rate > 0 ? (total_ - done_) / rate : 0.0;
}

void Progress::Advance(long n) {
  done_ += n;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (std::chrono::duration<double>(now - last_draw_).count() > 0.2 || done_ == total_) {
      last_draw_ = now;
      Print(false);
    }
  } else {
    const int decile = total_ > 0 ? static_cast<int>(10 * done_ / total_) : 0;
    if (decile != last_decile_ || std::chrono::duration<double>(now - last_draw_).count() >= min_interval_s_) {
      last_decile_ = decile;
      last_draw_ = now;
      Print(false);
    }
  }
}

void Progress::Print(bool final_line) {
  const double t = ElapsedSeconds();
  const double rate = Rate();
  const double eta = EtaSeconds();
  if (final_line) {
    std::fprintf(stderr, "%s%s: %ld %s in %.1f s (%.2f %s/s, %.0f %s/hour)%s\n", tty_ ? "\r\033[K" : "",
                 label_.c_str(), done_ - skipped_, unit_.c_str(), t, rate, unit_.c_str(), 3600 * rate, unit_.c_str(),
                 skipped_ ? (", " + std::to_string(skipped_) + " done before").c_str() : "");
  } else {
    std::fprintf(stderr, "%s%s: %ld/%ld %s, %.2f %s/s (%.0f/hour), ETA %.0f s%s", tty_ ? "\r\033[K" : "",
                 label_.c_str(), done_, total_, unit_.c_str(), rate, unit_.c_str(), 3600 * rate, eta,
                 tty_ ? "" : "\n");
  }
  std::fflush(stderr);
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (enabled_) Print(true);
}

}  // namespace whvs
