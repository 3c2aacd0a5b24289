// File-system helpers that keep outputs whole and never touch a user's inputs: write to a
// temporary name, rename when done; an output folder is only ever replaced when WHVS wrote it.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace whvs {

// The marker file WHVS writes into every output folder it makes (a small JSON: tool, command,
// version). `--overwrite` replaces only folders that hold it.
inline constexpr const char* kOutputMarker = ".whvs-output";

// `path` absolute and lexically normal ("a/./b/../c/" -> "/cwd/a/c"), without a trailing
// separator, the existing part resolved through symbolic links. Throws when `path` is empty.
std::filesystem::path NormalizePath(const std::filesystem::path& path);

// True when `inner` is `outer` or lies inside it (both normalized first).
bool PathIsWithin(const std::filesystem::path& inner, const std::filesystem::path& outer);

// True when `folder` is a folder that holds WHVS's output marker.
bool IsWhvsOutputFolder(const std::filesystem::path& folder);

// Writes the marker of `command` into `folder`.
void WriteOutputMarker(const std::filesystem::path& folder, const std::string& command);

// Throws whvs::Error (naming `flag` and the paths) when `out` is, contains or lies inside any
// folder of `inputs`, or is or contains any file of `inputs` (empty entries are skipped).
void CheckOutputOutsideInputs(const std::filesystem::path& out, const std::vector<std::filesystem::path>& inputs,
                              const std::string& flag = "--out");

// Throws whvs::Error (naming `flag` and the paths) unless `out` may be written as an output
// folder: CheckOutputOutsideInputs, and when it exists it is replaced only with `overwrite`
// and only when WHVS wrote it (kOutputMarker).
void CheckOutputFolder(const std::filesystem::path& out, const std::vector<std::filesystem::path>& inputs,
                       bool overwrite, const std::string& flag = "--out");

// Returns "<path>.tmp.<pid>" next to `path`.
std::filesystem::path TemporaryPathFor(const std::filesystem::path& path);

// True for the temporary names TemporaryPathFor makes ("NAME.tmp.DIGITS").
bool IsTemporaryPath(const std::filesystem::path& path);

// Calls write(tmp) with a temporary path next to `path`, then renames tmp -> path.
// On any exception the temporary file is removed and the exception rethrown.
void WriteAtomically(const std::filesystem::path& path,
                     const std::function<void(const std::filesystem::path& tmp)>& write);

// Moves the complete folder `partial` to `out`. An existing `out` (which must hold WHVS's
// marker) is first renamed aside and removed only once `partial` is in its place, so a
// failure at any point leaves the previous output whole.
void ReplaceFolder(const std::filesystem::path& partial, const std::filesystem::path& out);

// An output folder written whole: fill(partial) writes everything into "<out>.partial" (made
// fresh, empty, with WHVS's marker of `command`), which then replaces `out` (ReplaceFolder;
// callers check overwrite permission before, e.g. with CheckOutputFolder). On any exception
// the partial folder is removed and the exception rethrown, so `out` is never half-written.
// A "<out>.partial" that WHVS did not write is an error, never removed.
void WriteFolderAtomically(const std::filesystem::path& out, const std::string& command,
                           const std::function<void(const std::filesystem::path& partial)>& fill);

// Makes "<out>.partial" fresh and empty but for WHVS's marker of `command` (a stale one that
// WHVS wrote is removed first; one that WHVS did not write is an error) and returns it.
std::filesystem::path MakePartialFolder(const std::filesystem::path& out, const std::string& command);

// "<out>.partial" for the normalized `out`.
std::filesystem::path PartialFolderFor(const std::filesystem::path& out);

// Reads a whole text file; throws whvs::Error naming the file if it cannot be read.
std::string ReadTextFile(const std::filesystem::path& path);

}  // namespace whvs
