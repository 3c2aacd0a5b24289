#include "whvs/core/parallel.h"

#include <algorithm>
#include <cstdlib>
#include <vector>

#include "whvs/core/error.h"

#ifdef WHVS_WITH_MPI
#include <mpi.h>
#endif

namespace whvs {
namespace {

const char* Env(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

bool LaunchedByMpi() {
  if (const char* force = Env("WHVS_MPI")) return std::string(force) != "0";
  return Env("OMPI_COMM_WORLD_SIZE") || Env("PMI_SIZE") || Env("PMIX_RANK");
}

}  // namespace

bool HaveMpi() {
#ifdef WHVS_WITH_MPI
  return true;
#else
  return false;
#endif
}

ProcessGroup& ProcessGroup::World() {
  static ProcessGroup world;
  return world;
}

ProcessGroup::ProcessGroup() {
  if (!LaunchedByMpi()) return;
#ifdef WHVS_WITH_MPI
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (!initialized) {
    int provided = 0;
    MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  }
  mpi_ = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  if (const char* l = Env("OMPI_COMM_WORLD_LOCAL_SIZE")) local_size_ = std::max(1, std::atoi(l));
  std::atexit([] { ProcessGroup::World().Finalize(); });
#else
  const char* n = Env("OMPI_COMM_WORLD_SIZE");
  if (!n) n = Env("PMI_SIZE");
  WHVS_CHECK(!n || std::atoi(n) <= 1, "started by an MPI launcher with ", n ? n : "?",
             " processes, but this whvs was built without MPI (install libopenmpi-dev and rebuild; "
             "CMake option WHVS_WITH_MPI)");
#endif
}

void ProcessGroup::Barrier() {
#ifdef WHVS_WITH_MPI
  if (mpi_ && !finalized_) MPI_Barrier(MPI_COMM_WORLD);
#endif
}

std::string ProcessGroup::Broadcast(const std::string& value) {
#ifdef WHVS_WITH_MPI
  if (mpi_ && !finalized_ && size_ > 1) {
    unsigned long long n = value.size();
    MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
    std::vector<char> buf(value.begin(), value.end());
    buf.resize(size_t(n));
    // Chunks below 2^31 bytes (MPI counts are int).
    for (size_t off = 0; off < buf.size(); off += size_t(1) << 30) {
      const int count = int(std::min<size_t>(size_t(1) << 30, buf.size() - off));
      MPI_Bcast(buf.data() + off, count, MPI_CHAR, 0, MPI_COMM_WORLD);
    }
    return std::string(buf.begin(), buf.end());
  }
#endif
  return value;
}

bool ProcessGroup::AllTrue(bool ok) {
#ifdef WHVS_WITH_MPI
  if (mpi_ && !finalized_ && size_ > 1) {
    int in = ok ? 1 : 0, out = 0;
    MPI_Allreduce(&in, &out, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD);
    return out != 0;
  }
#endif
  return ok;
}

void ProcessGroup::Abort(int code) {
#ifdef WHVS_WITH_MPI
  if (mpi_ && !finalized_ && size_ > 1) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

void ProcessGroup::Finalize() {
#ifdef WHVS_WITH_MPI
  if (mpi_ && !finalized_) {
    finalized_ = true;
    int done = 0;
    MPI_Finalized(&done);
    if (!done) MPI_Finalize();
  }
#endif
}

std::string OnRootThenBroadcast(ProcessGroup& group, const std::function<std::string()>& fn) {
  std::string msg;
  std::exception_ptr root_error;
  if (group.rank() == 0) {
    try {
      msg = "ok\n" + fn();
    } catch (const Error& e) {
      root_error = std::current_exception();
      msg = std::string("error\n") + e.what();
    }
  }
  msg = group.Broadcast(msg);
  if (root_error) std::rethrow_exception(root_error);
  const size_t nl = msg.find('\n');
  const std::string head = msg.substr(0, nl), body = nl == std::string::npos ? "" : msg.substr(nl + 1);
  if (head != "ok") throw Error(body);
  return body;
}

}  // namespace whvs
