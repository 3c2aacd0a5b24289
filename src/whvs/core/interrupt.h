// What an interrupted command says and how it exits.
#pragma once

#include <string>

namespace whvs {

// From now on SIGINT and SIGTERM end the process at once with exit code 130 (SIGINT) or 143
// (SIGTERM), after writing "whvs: interrupted (SIGINT): <message>" to stderr. Nothing is
// cleaned up in the handler: outputs are written under temporary names and renamed when
// complete, so an interrupted command leaves its earlier outputs whole, and a resumable run
// (whvs reconstruct) keeps its finished frames for the next run. Calling it again replaces the
// message. A signal ignored when the process started (nohup) stays ignored.
void ExitOnInterrupt(const std::string& message);

}  // namespace whvs
