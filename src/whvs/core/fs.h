// File-system helpers that keep outputs whole: write to a temporary name, rename when done.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

namespace whvs {

// Returns "<path>.tmp.<pid>" next to `path`.
std::filesystem::path TemporaryPathFor(const std::filesystem::path& path);

// Calls write(tmp) with a temporary path next to `path`, then renames tmp -> path.
// On any exception the temporary file is removed and the exception rethrown.
void WriteAtomically(const std::filesystem::path& path,
                     const std::function<void(const std::filesystem::path& tmp)>& write);

// An output folder written whole: fill(partial) writes everything into "<out>.partial" (made
// fresh, empty), which then replaces `out` (an existing `out` is removed first: callers check
// overwrite permission before). On any exception the partial folder is removed and the
// exception rethrown, so `out` is never half-written.
void WriteFolderAtomically(const std::filesystem::path& out,
                           const std::function<void(const std::filesystem::path& partial)>& fill);

// Reads a whole text file; throws whvs::Error naming the file if it cannot be read.
std::string ReadTextFile(const std::filesystem::path& path);

}  // namespace whvs
