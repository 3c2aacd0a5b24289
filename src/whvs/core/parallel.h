// A process group for frame-parallel work: MPI when the program was started by an MPI
// launcher (mpirun/mpiexec, srun with PMI/PMIx), one process otherwise. The same binary runs
// in both cases; without MPI support compiled in (CMake WHVS_WITH_MPI off, or no MPI found)
// it is always one process, and a launch by mpirun is an error (every rank would write the
// same output).
//
// Detection (ProcessGroup::World, on first use): MPI is initialized when one of the
// launcher's variables is set: OMPI_COMM_WORLD_SIZE (Open MPI's mpirun), PMI_SIZE (MPICH,
// Slurm's PMI-2), PMIX_RANK (PMIx: Open MPI 5, srun --mpi=pmix). WHVS_MPI=1 forces MPI_Init
// (Open MPI then starts as a singleton of size 1), WHVS_MPI=0 never initializes MPI. Plain
// runs therefore pay nothing for MPI.
#pragma once

#include <functional>
#include <string>

namespace whvs {

class ProcessGroup {
 public:
  // The group of all processes of this run (initializes MPI on first call, see above).
  static ProcessGroup& World();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool mpi() const { return mpi_; }      // MPI initialized (also true for a singleton)
  // Processes of this group on this node (Open MPI: OMPI_COMM_WORLD_LOCAL_SIZE; else 1 or
  // the group size when unknown and all on one node cannot be told: 1).
  int local_size() const { return local_size_; }

  // Collective operations; no-ops (or identities) for one process.
  void Barrier();
  // Rank 0's `value` on every rank.
  std::string Broadcast(const std::string& value);
  // Logical AND of `ok` over all ranks.
  bool AllTrue(bool ok);
  // Ends every process of the group with exit code `code` (MPI_Abort); for one process,
  // std::exit(code).
  [[noreturn]] void Abort(int code);
  // MPI_Finalize (idempotent; also registered with atexit once MPI is initialized).
  void Finalize();

 private:
  ProcessGroup();
  int rank_ = 0, size_ = 1, local_size_ = 1;
  bool mpi_ = false, finalized_ = false;
};

// Runs `fn` on rank 0 and gives its result (or its error) to every rank: all ranks return the
// same string or all throw the same whvs::Error.
std::string OnRootThenBroadcast(ProcessGroup& group, const std::function<std::string()>& fn);

// True when this binary was built with MPI support.
bool HaveMpi();

}  // namespace whvs
