// whvs report: runs `python -m whvs.report ARGS` (python/whvs/report.py) with the package of
// this build first on PYTHONPATH, so that the figures need no pip install.
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.h"
#include "whvs/core/error.h"

namespace whvs::cli {

void setup_report(CLI::App& app, ReportCommand& c) {
  // Everything after "report" (options included) goes to the Python program, --help too.
  app.prefix_command();
  app.set_help_flag();
  app.allow_extras();
  app.callback([&app, &c]() { c.args = app.remaining(); });
}

int run_report(const ReportCommand& c) {
  const char* env_python = std::getenv("WHVS_PYTHON");
  const std::string python = env_python && *env_python ? env_python : WHVS_PYTHON_EXECUTABLE;
  const std::string dir = WHVS_PYTHON_DIR;
  if (std::filesystem::is_directory(dir)) {
    const char* old = std::getenv("PYTHONPATH");
    const std::string path = old && *old ? dir + ":" + old : dir;
    setenv("PYTHONPATH", path.c_str(), 1);
  }
  std::vector<std::string> argv_s = {python, "-m", "whvs.report"};
  argv_s.insert(argv_s.end(), c.args.begin(), c.args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::fflush(stdout);
  execvp(argv[0], argv.data());
  WHVS_THROW("report: cannot run ", python, " (", std::strerror(errno),
             "); set WHVS_PYTHON to a Python 3 with numpy, xarray and matplotlib");
}

}  // namespace whvs::cli
