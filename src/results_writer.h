// Everything a run writes goes through here: a results directory that only
// appears when the run is complete, the XDMF file for ParaView, JSON and CSV
// files (checked: a full disk is an error), and the pictures.
#pragma once

#include "hopper_model.h"

#include <filesystem>
#include <mpi.h>
#include <nlohmann/json.hpp>

namespace dolfinx::io
{
class XDMFFile;
}

namespace hopper
{

/// What a command writes at `--out`.
enum class OutputKind
{
  results_directory, ///< `run`: replaced whole, only if it is an earlier result
  directory,         ///< `analytic`, `critical-outlet`: files written into it
  mesh_file          ///< `mesh`: a gmsh .msh file
};

/// `out` as the user wrote it, made absolute and normal ("res/" -> "res",
/// "." -> the current directory's path). Throws InputError, before anything
/// is written, if writing there could destroy something that is not an
/// earlier result of hopper: the case file, an existing file or directory
/// of another kind, a results target that holds no summary.json, a parent
/// that is not a directory. `--out` is named in the message.
std::filesystem::path checked_output(const std::filesystem::path& out, OutputKind kind,
                                     const std::filesystem::path& case_file);

/// Results are written into a hidden sibling directory and moved into
/// place by commit(): an interrupted run never leaves a directory that looks
/// complete, and never destroys an earlier good result until it succeeds.
class ResultsDirectory
{
public:
  /// A run that does not commit leaves its partial results under the hidden
  /// name, for diagnosis; the target is untouched.
  ResultsDirectory(MPI_Comm comm, const std::filesystem::path& target);
  /// Where to write while the run is under way.
  const std::filesystem::path& path() const { return _work; }
  /// Replace `target` by the finished results (collective).
  void commit();
  /// Remove the partial results (bad input: nothing worth keeping).
  void discard();

private:
  MPI_Comm _comm;
  std::filesystem::path _target, _work;
};

/// The fields of the model as one XDMF time series (mesh, boundary tags, u,
/// stress, Ex, Ey, rho, active flag, s1_hist, cohesion, K); `time` labels
/// the step (the filling layer).
class FieldWriter
{
public:
  FieldWriter(const HopperModel& model, const std::filesystem::path& file);
  ~FieldWriter();
  void write(const HopperModel& model, double time);
  /// One more displacement-space field (the collapse mechanism), sampled at
  /// P1 like the displacement.
  void write_vector(const dolfinx::fem::Function<T>& f, double time);

private:
  std::unique_ptr<dolfinx::io::XDMFFile> _file;
  std::shared_ptr<dolfinx::fem::Function<T>> _u_p1; // P2 output is sampled at P1
  std::shared_ptr<dolfinx::fem::Function<T>> _v_p1; // ... and so is write_vector's
};

/// Write `text` to `file` (this rank). Throws std::runtime_error naming the
/// file and the system's reason if any byte cannot be written (a full disk
/// is an error, not a silently truncated file).
void write_text(const std::filesystem::path& file, const std::string& text);

/// Rank 0 writes `j` to `file` (pretty-printed), checked like write_text.
void write_json(MPI_Comm comm, const nlohmann::json& j,
                const std::filesystem::path& file);

/// Rank 0 runs `/usr/bin/python3 <scripts>/<script> <dir>` (the pictures,
/// matplotlib), its arguments passed as they are (no shell), its output
/// discarded. Returns false (and the caller warns) if it could not run or
/// failed: pictures are a convenience, never a reason to fail a run.
bool draw_pictures(MPI_Comm comm, const std::string& script, const std::filesystem::path& dir);

} // namespace hopper
