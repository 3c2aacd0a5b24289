#include "whvs/core/interrupt.h"

#include <unistd.h>

#include <csignal>
#include <cstring>

namespace whvs {

namespace {

// Preformatted, so that the handler only calls write() and _exit() (async-signal-safe).
char g_int_text[2048], g_term_text[2048];
size_t g_int_length = 0, g_term_length = 0;

void OnInterrupt(int sig) {
  if (sig == SIGINT) {
    (void)!::write(STDERR_FILENO, g_int_text, g_int_length);
    ::_exit(130);
  }
  (void)!::write(STDERR_FILENO, g_term_text, g_term_length);
  ::_exit(143);
}

size_t Format(char* buf, size_t size, const char* name, const std::string& message) {
  std::string text = std::string("\nwhvs: interrupted (") + name + "): " + message + "\n";
  if (text.size() >= size) text = text.substr(0, size - 2) + "\n";
  std::memcpy(buf, text.data(), text.size());
  return text.size();
}

}  // namespace

void ExitOnInterrupt(const std::string& message) {
  g_int_length = Format(g_int_text, sizeof(g_int_text), "SIGINT", message);
  g_term_length = Format(g_term_text, sizeof(g_term_text), "SIGTERM", message);
  struct sigaction sa {};
  sa.sa_handler = OnInterrupt;
  sigemptyset(&sa.sa_mask);
  // A signal the process was started with ignored (nohup, a background job of a script)
  // stays ignored, as the shell intends.
  for (int sig : {SIGINT, SIGTERM}) {
    struct sigaction old {};
    sigaction(sig, nullptr, &old);
    if (old.sa_handler != SIG_IGN) sigaction(sig, &sa, nullptr);
  }
}

}  // namespace whvs
